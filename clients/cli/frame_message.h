#pragma once

// A dataset frame as the scan message the service takes: shared by `clearance replay` and
// `clearance-bench service`, so that both send exactly what a user's replay sends.

#include <string>

#include "clearance/mapping/io/dataset.h"
#include "clearance/v1/map_service.pb.h"

namespace clearance::cli {

/// T as translation + unit quaternion.
void PoseToMessage(const Transform& T, v1::Pose* pose);
/// A depth frame as float32 depth in metres with its intrinsics; a cloud frame as packed points
/// (and confidences when it has them). Stamped with the frame index.
void FrameToScanMessage(const io::Frame& frame, const std::string& sensor_id, v1::ScanMessage* message);

}  // namespace clearance::cli
