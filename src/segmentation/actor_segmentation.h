#pragma once
// Actor / background segmentation of the frame-0 model (paper §3.3): a proximity graph over the
// model points (edge when closer than a threshold), its connected components, and the choice of
// the actor's component (or region growing from a seed point, which gives the same component).
// Since the model's point set is fixed and tracked, the labels hold for every frame.
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/point_cloud.h"
#include "core/trajectories.h"

namespace cmx {

struct ActorSegmentationOptions {
  double proximity_threshold = 0.03;  ///< graph edge when two frame-0 points are closer than this [m] (the actor must start farther from everything)
  int min_component_points = 50;      ///< components smaller than this are never the actor
  std::string rule = "auto";          ///< "auto" (motion, else skin) | "motion" | "skin"; a seed pixel overrides
  std::vector<int> seed_pixel;        ///< manual seed "u,v" in frame-0 pixels (empty = automatic)
  double seed_max_pixel_distance = 8; ///< the seed's model point must lie this close to the seed pixel [px]
  double motion_threshold = 0.01;     ///< motion rule: a component moves once its median displacement exceeds [m]
  /// Motion rule: the choice is made once a component has stayed above motion_threshold for
  /// this many frames after crossing it, and it is the component moved most at that frame. On
  /// noisy depth a small tracked fragment of a surface can drift past the threshold first and
  /// hover there (a drawer's piece at 11, 9, 9, ... mm from frame 1) or stay (12 mm at frame 10,
  /// the arm 6 mm then and 25 mm three frames on). 0 = the first to move.
  int motion_window_frames = 3;
  double min_skin_fraction = 0.3;     ///< skin rule: least fraction of skin-coloured points in the actor's component
  int merge_frames = 3;               ///< components starting to move within this many frames of the actor join it [frames]
  double merge_radius = 0.15;         ///< ... if they lie this close to the actor's component at frame 0 [m]

  template <class F>
  void ForEachField(F&& f) {
    f("proximity_threshold", proximity_threshold, "proximity graph edge length [m]");
    f("min_component_points", min_component_points, "smallest actor component [points]");
    f("rule", rule, "actor choice: auto | motion | skin (seed_pixel overrides)");
    f("seed_pixel", seed_pixel, "manual actor seed u,v in frame-0 pixels (empty = automatic)");
    f("seed_max_pixel_distance", seed_max_pixel_distance, "seed pixel to nearest model point [px]");
    f("motion_threshold", motion_threshold, "motion rule: median displacement that counts as moving [m]");
    f("motion_window_frames", motion_window_frames, "motion rule: decide once a component has stayed moving this many frames; the one moved most then [frames]");
    f("min_skin_fraction", min_skin_fraction, "skin rule: least skin-coloured fraction of the actor component");
    f("merge_frames", merge_frames, "components moving within this many frames of the actor join it (-1 = never)");
    f("merge_radius", merge_radius, "... when this close to the actor at frame 0 [m]");
  }
  void Check() const;
};

struct ActorSegmentationInput {
  const PointCloud* model = nullptr;                ///< frame-0 model (points, colors, pixels)
  const PointTrajectories* trajectories = nullptr;  ///< optional (motion rule); frame 0 = the model
  int image_width = 0, image_height = 0;            ///< frame size, to reject a seed pixel off the image
};

/// Optional, used under a moving camera: the frames' depth (trajectory frame -> metres) seen by
/// `camera`. A component moving against the scene is the actor only where the depth tells its
/// motion from the scene's (a patch the tracker left sliding along its own surface is not).
struct ActorDepthEvidence {
  const Camera* camera = nullptr;
  std::function<DepthImage(int frame)> depth;
};

struct ActorSegmentationResult {
  std::vector<int> component;           ///< per model point: its component id (0 = largest)
  std::vector<int> component_sizes;     ///< points per component, descending
  int actor_component = -1;           ///< the chosen component
  std::vector<int> merged_components;  ///< further components moving with it (fingers cut off by a gap), ascending
  std::vector<uint8_t> is_actor;        ///< per model point: 1 actor, 0 background
  std::vector<int> actor_indices;       ///< model indices of the actor (chosen + merged components), ascending
  std::string rule;                     ///< how the actor was chosen: "seed_pixel" | "motion" | "skin"
  int seed_point = -1;                  ///< model index of the seed (seed pixel / strongest skin response), -1 if none
  std::vector<int> component_motion_onset;     ///< per component: first frame its median exceeds motion_threshold (-1 = not by the frame the motion rule decided on)
  std::vector<double> component_motion;        ///< per component: median displacement at the frame the motion rule decided on [m] (0 = not moving then)
  std::vector<double> component_skin_fraction; ///< per component: fraction of skin-coloured points
  /// The most the scene's dominant rigid motion (fitted to all tracked points) moves the median
  /// point from frame 0 [m]; above motion_threshold (a moving camera) motions are taken against it.
  double scene_motion = 0;
  /// Moving components the depth could not tell from the scene's motion (see
  /// ActorDepthEvidence), ascending; they were not chosen.
  std::vector<int> unevidenced_components;
};

/// Skin-colour response per RGB colour in [0, 1]: 1 inside the YCrCb skin box (Chai & Ngan:
/// Cr 133..173, Cb 77..127) and the HSV hue/saturation range of skin, falling off outside.
std::vector<float> SkinResponse(const std::vector<Eigen::Vector3f>& colors);

/// Segments the actor. Throws std::invalid_argument on a seed pixel off the image, and
/// std::runtime_error when no component qualifies as the actor.
/// What SegmentActor throws when no component qualifies by its rule (nothing moves, nothing is
/// skin-coloured): the scene has no actor, which the interaction analysis reports as a result.
struct NoActorFound : std::runtime_error {
  using std::runtime_error::runtime_error;
};

ActorSegmentationResult SegmentActor(const ActorSegmentationInput& input, const ActorSegmentationOptions& options = {},
                                     const ActorDepthEvidence& evidence = {});

}  // namespace cmx
