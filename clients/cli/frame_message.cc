#include "frame_message.h"

#include "clearance/client/client.h"

namespace clearance::cli {

void PoseToMessage(const Transform& T, v1::Pose* pose) {
  const Eigen::Quaterniond q(T.rotation().cast<double>());
  pose->mutable_translation_m()->set_x(T.translation().x());
  pose->mutable_translation_m()->set_y(T.translation().y());
  pose->mutable_translation_m()->set_z(T.translation().z());
  pose->mutable_rotation()->set_w(q.w());
  pose->mutable_rotation()->set_x(q.x());
  pose->mutable_rotation()->set_y(q.y());
  pose->mutable_rotation()->set_z(q.z());
}

void FrameToScanMessage(const io::Frame& frame, const std::string& sensor_id, v1::ScanMessage* message) {
  if (frame.has_depth) {
    v1::IntegrateDepthRequest* r = message->mutable_depth();
    r->set_sensor_id(sensor_id);
    r->set_stamp_ns(frame.index);
    PoseToMessage(frame.T_W_S, r->mutable_sensor_pose());
    v1::DepthImage* d = r->mutable_depth();
    d->set_width_px(frame.depth.width);
    d->set_height_px(frame.depth.height);
    d->set_encoding(v1::DEPTH_ENCODING_FLOAT32);
    d->set_depth_scale_m(1.0);
    *d->mutable_data() = client::PackFloats(frame.depth.depth_m);
    d->mutable_intrinsics()->set_fx_px(frame.camera.fx);
    d->mutable_intrinsics()->set_fy_px(frame.camera.fy);
    d->mutable_intrinsics()->set_cx_px(frame.camera.cx);
    d->mutable_intrinsics()->set_cy_px(frame.camera.cy);
    return;
  }
  v1::IntegratePointCloudRequest* r = message->mutable_point_cloud();
  r->set_sensor_id(sensor_id);
  r->set_stamp_ns(frame.index);
  PoseToMessage(frame.T_W_S, r->mutable_sensor_pose());
  const auto& p = frame.cloud.points_S;
  *r->mutable_points_xyz_f32() = std::string(reinterpret_cast<const char*>(p.data()), p.size() * sizeof(Vec3f));
  if (!frame.cloud.confidence.empty()) *r->mutable_confidence_f32() = client::PackFloats(frame.cloud.confidence);
}

}  // namespace clearance::cli
