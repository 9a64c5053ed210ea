#pragma once
// Contact detection (paper §3.4): actor and background are in contact when the minimum distance
// between their tracked points falls below a threshold. A hysteresis (enter below one
// threshold, leave above a larger one), a minimum duration and the merging of short gaps keep
// noise from flickering the state; each interval's ends then move to where the distance comes
// within a margin of the one held in contact. Gives when (intervals) and where (a 3D point per
// frame).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "core/trajectories.h"

namespace cmx {

struct ContactOptions {
  double enter_threshold = 0.03;   ///< contact begins when the actor-background distance falls below [m] (the frame-0 model sees the back of the hand: touching reads 15-25 mm)
  double exit_threshold = 0.035;   ///< and ends when it rises above [m] (>= enter_threshold)
  int min_frames = 3;              ///< intervals shorter than this are dropped [frames]
  /// Intervals separated by at most this many frames are merged [frames]. With kinect noise the
  /// tracked hand's distance rises past the exit threshold for 2-3 frames in the middle of a
  /// grasp (door, seeds 1 and 2), which split one interaction in two; a real release and
  /// re-grasp takes longer than 0.1 s.
  int max_gap_frames = 3;
  bool refine_ends = true;         ///< move each interval's ends to where the hand reaches (leaves) the distance it holds
  double hold_margin = 0.006;      ///< refine_ends: in contact while within this of the interval's median distance [m]
  int release_window_frames = 3;   ///< posed hold and offset_to_release: a release rises more than hold_margin above the distance of this many frames before [frames]
  /// refine_ends: the offset then goes on through the hysteresis interval by the posed hold's
  /// rule (within hold_margin of the distance held over the interval's second half, or of the
  /// release window's), on the trajectories' own distances.
  bool offset_to_release = true;
  /// refine_ends: the offset within hold_margin of the median over the interval's second half
  /// where that is lower than the whole interval's (the hold the offset ends).
  bool offset_from_second_half = true;
  /// Posed hold: where the distance held on the posed object over the interval's second half is
  /// above exit_threshold (the segment lacks the part the hand holds: a handle the tracker
  /// dragged off its door), the hold goes on while within hold_margin of that distance.
  bool posed_hold_beyond_exit = true;
  /// Contact point: "centroid" of the background points within point_band of the closest
  /// distance, or the "closest_pair"'s midpoint. A grasping hand is nearly equally close along
  /// the handle, so the closest pair lands anywhere on it (docs/contact.md: 2-6 cm off the
  /// true patch centre; the centroid 1-4 cm, noise-free).
  std::string point = "centroid";
  /// centroid: background points within (min distance + band) of the actor [m]. The tracked hand
  /// points are its outside, 1.5-2.5 cm from what it touches, so the band spans about that.
  double point_band = 0.02;
  /// Per frame, actor points in a proximity component (edges shorter than actor_proximity at
  /// that frame) of fewer than this many points are not the hand: the tracker tore them off it.
  /// With kinect noise a single hand point stayed on a drawer's handle 27 mm away after the
  /// release while the hand left (all other points > 72 mm), and held the contact 21 frames
  /// past it (docs/contact.md). 1 = every actor point counts (the paper's minimum distance).
  int min_actor_component = 2;
  double actor_proximity = 0.03;  ///< [m], as actor.proximity_threshold: the frame-0 actor is one such component

  template <class F>
  void ForEachField(F&& f) {
    f("enter_threshold", enter_threshold, "contact begins below this actor-background distance [m]");
    f("exit_threshold", exit_threshold, "contact ends above this distance [m] (>= enter_threshold)");
    f("min_frames", min_frames, "shortest interval kept [frames]");
    f("max_gap_frames", max_gap_frames, "gaps up to this long are merged [frames]");
    f("refine_ends", refine_ends, "ends at the first/last frame within hold_margin of the interval's median distance");
    f("hold_margin", hold_margin, "refine_ends: margin above the median distance held in contact [m]");
    f("release_window_frames", release_window_frames, "contact held on the posed object, and offset_to_release: ends where the distance rises more than hold_margin above its minimum over this many frames before, and above the held one (0 = the held one only) [frames]");
    f("offset_from_second_half", offset_from_second_half, "refine_ends: the offset against the second half's median distance where lower than the whole interval's");
    f("posed_hold_beyond_exit", posed_hold_beyond_exit, "posed hold: held farther than exit_threshold, it goes on within hold_margin of that distance");
    f("offset_to_release", offset_to_release, "refine_ends: the offset goes on through the hysteresis interval until the hand departs (the posed hold's rule)");
    f("point", point, "contact point: centroid | closest_pair");
    f("point_band", point_band, "centroid: band above the minimum distance [m]");
    f("min_actor_component", min_actor_component, "per frame, actor points in proximity components smaller than this are left out (torn off the hand; 1 = all count)");
    f("actor_proximity", actor_proximity, "min_actor_component: proximity graph edge length at each frame [m]");
  }
  void Check() const;
};

struct ContactInput {
  const PointTrajectories* trajectories = nullptr;  ///< all model points, camera frame
  const std::vector<uint8_t>* is_actor = nullptr;   ///< per model point: 1 actor, 0 background
  /// Per model point, the first frame it was seen (a model that grew); before it, its carried-back
  /// rows are no evidence of contact. Null = every point from frame 0.
  const std::vector<int>* first_rows = nullptr;
};

struct ContactInterval {
  int onset = 0;   ///< first frame in contact (trajectory frame index)
  int offset = 0;  ///< last frame in contact, inclusive
  std::vector<Eigen::Vector3f> points;  ///< contact point per frame onset..offset (camera frame) [m]
  double min_distance = 0;              ///< smallest actor-background distance within [m]
  int frames() const { return offset - onset + 1; }
};

struct ContactResult {
  std::vector<float> distance;              ///< per frame: minimum actor-background distance [m]
  std::vector<int> closest_actor;           ///< per frame: model index of the closest actor point
  std::vector<int> closest_background;      ///< per frame: model index of the closest background point
  std::vector<Eigen::Vector3f> point;       ///< per frame: contact point as if in contact [m]
  std::vector<int> actor_points_left_out;   ///< per frame: actor points in components below min_actor_component
  std::vector<ContactInterval> interactions;  ///< in time order
};

/// The interval logic alone, on a per-frame distance curve: hysteresis, gap merging, the ends
/// refined to the distance held in contact (refine_ends), then the minimum duration. Returns
/// inclusive [onset, offset] pairs in time order.
std::vector<std::pair<int, int>> ContactIntervals(const std::vector<float>& distance, const ContactOptions& options = {});

/// Per frame distances and contact points (kd-tree over the actor's points at frame t, less
/// those torn off the hand (min_actor_component), queried with every background point), then
/// ContactIntervals. No actor or no background points is an error (std::invalid_argument); no
/// contact is an empty interaction list.
ContactResult DetectContacts(const ContactInput& input, const ContactOptions& options = {});

/// The contact held on the posed object: per frame onset..last, the smallest distance between
/// the actor's points (less those torn off the hand, as in DetectContacts) and the object
/// segment's points at onset moved by the object's motion (`motion[t - onset]`, relative to
/// onset). Where the segment's own trajectories drift (a handle dragged off with the hand, a
/// pitcher turning the frame-0 model's side away) its tracked rigid pose still puts it where
/// the hand is.
struct PosedContact {
  int offset = 0;                       ///< the interval's last frame: >= the given offset, <= last
  std::vector<float> distance;          ///< per frame onset..last [m]
  std::vector<Eigen::Vector3f> points;  ///< closest-pair midpoints of the frames added after the given offset
};

/// The interval [onset, offset] goes on after `offset` while that distance is at most
/// exit_threshold (with posed_hold_beyond_exit, or the held distance plus hold_margin where that
/// is more) and, with refine_ends, at most hold_margin above its median over the
/// interval's second half (the distance held in contact at its end) or above its minimum over
/// the release_window_frames before (a release departs: a slow creep of the measured
/// distance, a pose error growing, is not one), across gaps of up to max_gap_frames; it
/// never ends before `offset` or after `last`. `motion` holds last - onset + 1 poses. The held
/// distance's frames start no earlier than `held_from` (an interval joined across frames where
/// the hand's tracked points were lost: the last contact's frames; -1 = onset).
/// Throws std::invalid_argument on inconsistent input (frames, sizes, empty point sets).
PosedContact HoldContactOnPosedObject(const PointTrajectories& trajectories, const std::vector<int>& actor,
                                      const std::vector<int>& segment, int onset, int offset, int last,
                                      const std::vector<Eigen::Isometry3d>& motion, const ContactOptions& options = {},
                                      int held_from = -1);

}  // namespace cmx
