#pragma once
// BVH export of an SMPL motion (model/drivers/smpl.h): the 24-joint SMPL hierarchy with
// the motion's rest offsets (metres; SMPL's mean body unless given), in SPEC §7's W
// (y up, facing +z: BVH's own convention), the pelvis with 6 channels (position, then Z Y X rotation),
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
