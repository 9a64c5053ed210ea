#pragma once
// The interaction analysis (paper §3.3-3.5), the stages after tracking as one stage: actor
// segmentation, contact detection, then per contact interval the object's segment and motion,
// with the feedback between contact and object (docs/object.md §5.3): a contact is held while
// the actor stays on the posed object, held contacts that reach the next interval join it, and
// an interval whose object did not move is a static contact, not an interaction. Works on
// trajectories from any tracker; the frames are optional (frame evidence, object tracking).
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "contact/contact_detection.h"
#include "core/camera.h"
#include "core/image.h"
#include "core/point_cloud.h"
#include "core/trajectories.h"
#include "motion/object_motion.h"
#include "segmentation/actor_segmentation.h"

namespace cmx {

/// The options the analysis reads (stages actor, contact, object and run.seed,
/// run.keep_static_contacts of `cmx run`).
struct InteractionOptions {
  ActorSegmentationOptions actor;
  ContactOptions contact;
  ObjectMotionOptions object;
  unsigned long seed = 1;             ///< seeds the object stage's subsampling, k-means++ and RANSAC
  bool keep_static_contacts = false;  ///< keep contacts whose object does not move as interactions
};

/// The stages after tracking, their results per model point and per interaction.
struct InteractionAnalysis {
  ActorSegmentationResult actor;
  ContactResult contact;            ///< every contact interval found
  std::vector<int> interactions;    ///< indices into contact.interactions kept as interactions (in time order)
  std::vector<int> static_contacts; ///< indices into contact.interactions dropped: nothing moved
  std::vector<ObjectMotionResult> objects;  ///< per kept interaction
  std::vector<uint8_t> labels;      ///< per model point: 0 background, 1 actor, k + 1 object of interaction k (k from 1)
  std::vector<std::pair<std::string, double>> stage_seconds;  ///< "actor", "contact", "object"
  /// The object stage's time by part, summed over its runs (a joined interval runs it again):
  /// ObjectStageSeconds' parts, then "hold" (HoldContactOnObject).
  std::vector<std::pair<std::string, double>> object_seconds_by_phase;
  std::string no_actor;             ///< non-empty: no actor was found (why); nothing else ran
};

/// The points a growing model gained (tracker.grow_distance), after the frame-0 model's in the
/// trajectories: each one's first row and the points of the surface it continues (its anchors,
/// of lower index), whose motion carried it back to row 0.
struct GainedPoints {
  std::vector<int> first_rows;              ///< per point of the trajectories (0 for the frame-0 model)
  std::vector<std::array<int, 6>> anchors;  ///< per gained point
};

/// Depth of a trajectory frame (0 = the model's frame) [m], for object.frame_evidence.
using FrameDepthSource = std::function<DepthImage(int frame)>;
/// Back-projected cloud of a trajectory frame, for object.track_on_frames.
using FrameCloudSource = std::function<PointCloud(int frame)>;

/// Actor segmentation, contact detection and object segmentation + motion on a model and its
/// trajectories (frame 0 = the model). image_width/height bound the seed pixel. Frame indices
/// in the result are trajectory frames. With a camera and frame sources the object stage may
/// use the frames (object.frame_evidence, object.track_on_frames). A scene without an actor
/// (NoActorFound) is a result: `no_actor` says why, labels are all 0, no interaction. `stage`
/// (optional) holds the stage running, so a caller that catches an error can name it. With
/// `gained` (a model that grew), the actor is segmented on the frame-0 model's points and each
/// gained point is the actor when most of its anchors are; contact counts each point from its
/// first row.
InteractionAnalysis AnalyzeTrajectories(const PointCloud& model, const PointTrajectories& trajectories, int image_width,
                                        int image_height, const InteractionOptions& options,
                                        const Camera* camera = nullptr, const FrameDepthSource& depth = {},
                                        const FrameCloudSource& frame_cloud = {}, std::string* stage = nullptr,
                                        const GainedPoints* gained = nullptr);

}  // namespace cmx
