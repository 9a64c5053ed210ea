#include "interaction/interaction_analysis.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

#include "core/log.h"
#include "core/point_kdtree.h"

namespace cmx {

namespace {

// The posed segment's RMS displacement from frame `from` to frame `to` (both within the poses).
double PosedDisplacement(const PointTrajectories& traj, const ObjectMotionResult& obj, int onset, int from, int to) {
  if (obj.segment.empty()) return 0;
  const Eigen::Isometry3d step = obj.motion[to - onset] * obj.motion[from - onset].inverse();
  const Eigen::Isometry3d& at_from = obj.motion[from - onset];
  double sum = 0;
  for (int i : obj.segment) {
    const Eigen::Vector3d p = at_from * traj.at(onset, i).cast<double>();
    sum += (step * p - p).squaredNorm();
  }
  return std::sqrt(sum / static_cast<double>(obj.segment.size()));
}

// The distance from q to the nearest point of the segment as posed at frame t.
double DistanceToPosedSegment(const PointTrajectories& traj, const ObjectMotionResult& obj, int onset, int t,
                              const Eigen::Vector3f& q) {
  const Eigen::Isometry3f T = obj.motion[t - onset].cast<float>();
  float best = std::numeric_limits<float>::infinity();
  for (int i : obj.segment) best = std::min(best, (T * traj.at(onset, i) - q).squaredNorm());
  return std::sqrt(static_cast<double>(best));
}

// object.hold_contact_on_pose: interval c of `contact` lasts while the actor stays on its (moved)
// object as the object tracking (through `obj`'s last pose) places it; the object's per-frame
// arrays are then cut back to the interval; the held distance from frame held_from on (see
// HoldContactOnPosedObject). *moved_after: the posed segment's RMS displacement
// from the interval's (held) end to the last tracked frame, the one before the next interval,
// when that interval's first contact point lies within contact.exit_threshold of the segment
// posed there (else 0).
void HoldContactOnObject(const PointTrajectories& traj, const std::vector<int>& actor,
                         const std::vector<uint8_t>& is_actor, size_t c, const InteractionOptions& options,
                         ContactResult* contact, ObjectMotionResult* obj, std::ostringstream* log, int held_from,
                         double* moved_after) {
  ContactInterval& ci = contact->interactions[c];
  const int last = ci.onset + static_cast<int>(obj->motion.size()) - 1;
  PosedContact held;
  held.offset = ci.offset;  // a static contact or nothing tracked after it: the interval as it is
  if (obj->moved && last > ci.offset && !obj->segment.empty())
    held = HoldContactOnPosedObject(traj, actor, obj->segment, ci.onset, ci.offset, last, obj->motion, options.contact,
                                    held_from);
  *moved_after = 0;
  if (obj->moved && last > held.offset && c + 1 < contact->interactions.size() &&
      !contact->interactions[c + 1].points.empty() &&
      DistanceToPosedSegment(traj, *obj, ci.onset, last, contact->interactions[c + 1].points.front()) <=
          options.contact.exit_threshold)
    *moved_after = PosedDisplacement(traj, *obj, ci.onset, held.offset, last);
  const size_t frames = static_cast<size_t>(held.offset - ci.onset + 1);
  obj->motion.resize(frames);
  obj->ransac_inliers.resize(frames);
  obj->motion_inliers.resize(frames);
  obj->residual_rms.resize(frames);
  if (held.offset == ci.offset) return;
  *log << " (held on the posed object: contact " << ci.offset << " -> " << held.offset << ")";
  obj->extended_frames += held.offset - ci.offset;
  if (options.object.closer_to_motion_on_hold) {
    const int added = AddPointsCloserToTheHeldMotion(traj, is_actor, ci.onset, options.object, obj);
    *log << " (closer to the held motion: +" << added << ")";
  }
  ci.points.insert(ci.points.end(), held.points.begin(), held.points.end());
  ci.offset = held.offset;
}

// The value more than half of a gained point's anchors have in `values`, or -1.
int MajorityOfAnchors(const std::array<int, 6>& anchors, const std::vector<uint8_t>& values) {
  for (int x : anchors) {
    const int votes = static_cast<int>(std::count_if(anchors.begin(), anchors.end(), [&](int y) { return values[y] == values[x]; }));
    if (2 * votes > static_cast<int>(anchors.size())) return values[x];
  }
  return -1;
}

// The actor of a model that grew: segmented on the frame-0 model's points (the gained points'
// carried-back rows are not seen motion), then each gained point, in order, is the actor when
// most of its anchors are.
ActorSegmentationResult SegmentActorOfGrownModel(const PointCloud& model, const PointTrajectories& traj,
                                                 const GainedPoints& gained, int width, int height,
                                                 const ActorSegmentationOptions& options, const ActorDepthEvidence& evidence) {
  const int n = traj.points, n0 = n - static_cast<int>(gained.anchors.size());
  if (static_cast<int>(gained.first_rows.size()) != n || n0 <= 0)
    throw std::invalid_argument("AnalyzeTrajectories: " + std::to_string(gained.first_rows.size()) + " first rows and " +
                                std::to_string(gained.anchors.size()) + " gained points for " + std::to_string(n) +
                                " trajectories");
  std::vector<int> first(n0);
  for (int i = 0; i < n0; ++i) first[i] = i;
  const PointCloud model0 = model.Select(first);
  PointTrajectories traj0(traj.frames, n0);
  for (int t = 0; t < traj.frames; ++t) std::copy_n(&traj.at(t, 0), n0, &traj0.at(t, 0));
  ActorSegmentationResult r = SegmentActor({&model0, &traj0, width, height}, options, evidence);
  r.is_actor.resize(n, 0);
  r.component.resize(n, -1);
  for (int i = n0; i < n; ++i) {
    for (int a : gained.anchors[i - n0])
      if (a < 0 || a >= i) throw std::invalid_argument("AnalyzeTrajectories: gained point " + std::to_string(i) +
                                                       " has anchor " + std::to_string(a) + ", not an earlier point");
    r.is_actor[i] = MajorityOfAnchors(gained.anchors[i - n0], r.is_actor) == 1 ? 1 : 0;
    r.component[i] = r.component[gained.anchors[i - n0][0]];
    if (r.is_actor[i]) r.actor_indices.push_back(i);
  }
  return r;
}

// The rows from which each point counts for contact: its first row, except that a gained point
// that is not the actor but appeared within `near` of it counts never (a surface seen first
// against the hand is the hand's own new side as often as the object's; the object's points
// seen before tell the contact).
std::vector<int> ContactFirstRows(const PointTrajectories& traj, const GainedPoints& gained,
                                  const std::vector<uint8_t>& is_actor, double near) {
  std::vector<int> rows = gained.first_rows;
  const int n = traj.points, n0 = n - static_cast<int>(gained.anchors.size());
  std::vector<int> actor;
  for (int i = 0; i < n; ++i)
    if (is_actor[i]) actor.push_back(i);
  for (int begin = n0; begin < n;) {
    int end = begin;
    while (end < n && gained.first_rows[end] == gained.first_rows[begin]) ++end;
    const int r = gained.first_rows[begin];
    std::vector<Eigen::Vector3f> seen;
    for (int a : actor)
      if (gained.first_rows[a] <= r) seen.push_back(traj.at(r, a));
    if (!seen.empty()) {
      const PointKdTree tree(seen);
      const float near2 = static_cast<float>(near * near);
      for (int i = begin; i < end; ++i)
        if (!is_actor[i] && tree.Nearest(traj.at(r, i), near2) >= 0) rows[i] = traj.frames;
    }
    begin = end;
  }
  return rows;
}

}  // namespace

InteractionAnalysis AnalyzeTrajectories(const PointCloud& model, const PointTrajectories& traj, int image_width,
                                        int image_height, const InteractionOptions& options, const Camera* camera,
                                        const FrameDepthSource& depth, const FrameCloudSource& frame_cloud,
                                        std::string* stage, const GainedPoints* gained) {
  if (traj.points != static_cast<int>(model.size()))
    throw std::invalid_argument("AnalyzeTrajectories: " + std::to_string(traj.points) + " trajectories for " +
                                std::to_string(model.size()) + " model points");
  InteractionAnalysis out;
  out.labels.assign(model.size(), 0);
  Stopwatch sw;
  if (stage) *stage = "actor";
  try {
    if (gained && !gained->anchors.empty()) {
      out.actor = SegmentActorOfGrownModel(model, traj, *gained, image_width, image_height, options.actor, {camera, depth});
    } else {
      out.actor = SegmentActor({&model, &traj, image_width, image_height}, options.actor, {camera, depth});
    }
  } catch (const NoActorFound& e) {
    // Nothing moves and nothing looks like skin: a scene without an actor (a static scene, a
    // moving camera) has no interaction, which is a result. A seed pixel the user gave that
    // finds no point is an error (SegmentActor throws it as such).
    LogInfo(std::string("actor: no actor found (") + e.what() + ")");
    out.no_actor = e.what();
    out.actor.rule = "none";
    out.actor.is_actor.assign(model.size(), 0);
    for (const char* name : {"actor", "contact", "object"}) out.stage_seconds.emplace_back(name, name == std::string("actor") ? sw.seconds() : 0.0);
    return out;
  }
  out.stage_seconds.emplace_back("actor", sw.seconds());
  {
    std::ostringstream s;
    s << "actor: " << out.actor.actor_indices.size() << " of " << model.size() << " points (rule " << out.actor.rule
      << ", component " << out.actor.actor_component << " of " << out.actor.component_sizes.size() << ")";
    LogInfo(s.str());
  }
  if (out.actor.actor_indices.size() == model.size())
    throw std::runtime_error("actor segmentation: the actor's component is the whole model (no background); "
                             "lower actor.proximity_threshold");

  sw.reset();
  if (stage) *stage = "contact";
  std::vector<int> contact_rows;
  if (gained) contact_rows = ContactFirstRows(traj, *gained, out.actor.is_actor, options.contact.enter_threshold);
  out.contact = DetectContacts({&traj, &out.actor.is_actor, gained ? &contact_rows : nullptr}, options.contact);
  out.stage_seconds.emplace_back("contact", sw.seconds());
  LogInfo("contact: " + std::to_string(out.contact.interactions.size()) + " interval(s)");

  sw.reset();
  if (stage) *stage = "object";
  for (int i : out.actor.actor_indices) out.labels[i] = 1;
  ObjectStageSeconds object_seconds;
  double hold_seconds = 0;
  for (size_t c = 0; c < out.contact.interactions.size(); ++c) {
    ContactInterval& ci = out.contact.interactions[c];
    ObjectMotionInput in;
    in.trajectories = &traj;
    in.is_actor = &out.actor.is_actor;
    in.onset = ci.onset;
    in.offset = ci.offset;
    in.contact_point = ci.points.front();
    in.seed = options.seed + 1000003ul * (c + 1);
    in.camera = camera;
    in.depth = depth;
    in.frame_cloud = frame_cloud;
    in.normals = &model.normals;
    in.colors = &model.colors;
    const bool hold = options.object.hold_contact_on_pose && options.object.track_on_frames && frame_cloud;
    ObjectMotionResult obj;
    std::ostringstream s;
    int held_from = -1;  // joined across a lost hand: the held distance of the last contact's frames
    for (;;) {
      if (hold)  // track on through the frame before the next interval
        in.track_through = c + 1 < out.contact.interactions.size() ? out.contact.interactions[c + 1].onset - 1 : traj.frames - 1;
      obj = SegmentObject(in, options.object);
      object_seconds += obj.seconds;
      s << "object: contact " << ci.onset << ".." << ci.offset << ": segment " << obj.segment.size()
        << " points, moved " << obj.max_displacement << " m";
      if (!obj.fragments.empty()) s << " (fragments set aside: " << obj.fragments.size() << " points)";
      if (options.object.closer_to_motion_ratio > 0) s << " (closer to the motion: +" << obj.closer_added << ")";
      if (options.object.frame_evidence && depth)
        s << " (frame evidence: +" << obj.evidence_added << " -" << obj.evidence_removed << ")";
      if (!hold) break;
      const int trajectories_offset = ci.offset;
      const Stopwatch hold_sw;
      double moved_after = 0;
      HoldContactOnObject(traj, out.actor.actor_indices, out.actor.is_actor, c, options, &out.contact, &obj, &s,
                          held_from, &moved_after);
      hold_seconds += hold_sw.seconds();
      if (c + 1 >= out.contact.interactions.size()) break;
      // Held on the posed object to within the gap merge's reach of the next interval: one
      // contact, as the gap merge would have made it had the trajectories shown the hold
      // (kinect drawer seed 4: held to 84, the hand's trajectories back at 85-90, taken for a
      // second, false interaction). Or the posed object went on moving up to the next
      // interval, which touches it: the hand held it unseen. The object stage runs again on the
      // joined interval.
      const ContactInterval& after = out.contact.interactions[c + 1];
      const bool held_to_next =
          ci.offset != trajectories_offset && after.onset - ci.offset - 1 <= options.contact.max_gap_frames;
      const bool moved_to_next =
          options.object.join_moved_distance > 0 && moved_after >= options.object.join_moved_distance;
      if (!held_to_next && !moved_to_next) break;
      const ContactInterval next = out.contact.interactions[c + 1];
      if (moved_to_next && !held_to_next) {
        s << " (the posed object moved " << moved_after << " m up to the next contact)";
        held_from = next.onset;
      }
      out.contact.interactions.erase(out.contact.interactions.begin() + static_cast<std::ptrdiff_t>(c + 1));
      for (int t = ci.offset + 1; t < next.onset; ++t) ci.points.push_back(out.contact.point[t]);
      ci.points.insert(ci.points.end(), next.points.begin(), next.points.end());
      ci.offset = next.offset;
      ci.min_distance = std::min(ci.min_distance, next.min_distance);
      in.offset = ci.offset;
      s << " (joined with contact " << next.onset << ".." << next.offset << "); ";
    }
    if (!obj.moved && !options.keep_static_contacts) {
      LogInfo(s.str() + " -> nothing moved, not an interaction");
      out.static_contacts.push_back(static_cast<int>(c));
      continue;
    }
    LogInfo(s.str());
    out.interactions.push_back(static_cast<int>(c));
    const int k = static_cast<int>(out.objects.size()) + 1;
    if (k + 1 <= 255 && obj.moved)
      for (int i : obj.segment)
        if (out.labels[i] == 0) out.labels[i] = static_cast<uint8_t>(k + 1);  // an earlier interaction keeps its points
    out.objects.push_back(std::move(obj));
  }
  if (gained && !gained->anchors.empty()) {
    // A gained point that is not the actor takes the label most of its anchors have (the object
    // stage's motion evidence for it before it was seen is its anchors' own).
    const int n0 = traj.points - static_cast<int>(gained->anchors.size());
    for (int i = n0; i < traj.points; ++i) {
      if (out.labels[i] == 1) continue;
      const int label = MajorityOfAnchors(gained->anchors[i - n0], out.labels);
      if (label >= 0 && label != 1) out.labels[i] = static_cast<uint8_t>(label);
    }
  }
  out.stage_seconds.emplace_back("object", sw.seconds());
  out.object_seconds_by_phase = {{"segment", object_seconds.segment},
                                 {"frame_evidence", object_seconds.frame_evidence},
                                 {"track_read", object_seconds.track_read},
                                 {"track_icp", object_seconds.track_icp},
                                 {"track_grow", object_seconds.track_grow},
                                 {"hold", hold_seconds}};
  return out;
}

}  // namespace cmx
