#pragma once
// BVH export of an SMPL motion (model/drivers/smpl.h): the 24-joint SMPL hierarchy with
// its rest offsets (metres), the pelvis with 6 channels (position, then Z Y X rotation),
// every other joint 3 (Zrotation Yrotation Xrotation: R = Rz · Ry · Rx, degrees), one
// frame per motion frame at 60 fps. Leaves (feet, head, hands) end in an End Site 5 cm
// along their own bone's direction (BVH needs one; it carries no data).
#include <string>

#include "model/drivers/smpl.h"

namespace imutext {

std::string bvh_text(const smpl::Motion& motion);
// Writes bvh_text(motion) to path; throws Error naming the file when it cannot.
void write_bvh(const std::string& path, const smpl::Motion& motion);

}  // namespace imutext
