// imutext export: the poses `imutext run` wrote as a 24-joint SMPL motion
// (model/drivers/smpl.h), written as BVH (model/io/bvh.h) or as SMPL parameters.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "model/drivers/smpl.h"
#include "model/io/bvh.h"
#include "model/io/config.h"
#include "model/io/quote.h"
#include "model/io/safetensors.h"
#include "tools/cli/cli_common.h"

namespace imutext::cli {

namespace {
// A tensor of the poses file as float32 with the expected shape (L from rotmat).
std::vector<float> need(const SafeTensors& f, const std::string& name, const std::vector<int64_t>& shape) {
  if (!f.has(name))
    throw Error(f.path() + ": no tensor '" + name + "' (expected " + shape_string(shape) +
                "; export reads what `imutext run` writes)");
  if (f.info(name).shape != shape)
    throw Error(f.path() + ": tensor '" + name + "' has shape " + shape_string(f.info(name).shape) + ", expected " +
                shape_string(shape));
  return f.to_f32(name, shape);
}
}  // namespace

namespace {
smpl::Motion read_motion(const std::string& path) {
  const SafeTensors f = SafeTensors::open(path);
  // Offline runs also wrote the SPEC §7 smoothed pose: that is the one to animate.
  const std::string sfx = f.has("rotmat_smoothed") ? "_smoothed" : "";
  if (!f.has("rotmat" + sfx))
    throw Error(path + ": no tensor 'rotmat' [L,15,3,3] (export reads what `imutext run` writes)");
  const auto& shape = f.info("rotmat" + sfx).shape;
  if (shape.size() != 4 || shape[0] < 1 || shape[2] != 3 || shape[3] != 3)
    throw Error(path + ": tensor 'rotmat" + sfx + "' has shape " + shape_string(shape) + ", expected [L, J, 3, 3]");
  const int64_t L = shape[0];
  const auto rotmat = need(f, "rotmat" + sfx, shape);
  const auto root = need(f, "root_rotmat", {L, 3, 3});
  const auto vel = need(f, "root_vel" + sfx, {L, 3});
  // The joints the model regressed: `run` stores the model's list (SPEC §2 "joints").
  Config cfg;
  if (f.metadata().count("imutext.joints")) {
    const auto j = nlohmann::json::parse(f.metadata_value("imutext.joints"), nullptr, false);
    if (!j.is_array() || !std::all_of(j.begin(), j.end(), [](const auto& x) { return x.is_number_integer(); }))
      throw Error(path + ": metadata imutext.joints is not a list of joint indices");
    cfg.joints = j.get<std::vector<int>>();
  }
  if (static_cast<int64_t>(cfg.joints.size()) != shape[1])
    throw Error(path + ": rotmat has " + std::to_string(shape[1]) + " joints, the joint list " +
                std::to_string(cfg.joints.size()));
  return smpl::build_motion(cfg, rotmat.data(), root.data(), vel.data(), L);
}
}  // namespace

int cmd_export(const Args& a) {
  const std::string in = a.need("poses"), out = output_option(a), format = a.need("format");
  if (format != "bvh" && format != "smpl") throw Error("--format must be bvh or smpl, got " + quote(format));
  const smpl::Motion m = read_motion(in);
  if (format == "bvh") {
    write_bvh(out, m);
  } else {
    SafeTensorsWriter w;
    w.set_metadata("imutext.format", "1");
    w.set_metadata("imutext.smpl_fps", "60");
    const int64_t L = m.frames;
    w.add_f32("pose", {L, smpl::kJoints, 3}, smpl::axis_angles(m));
    w.add_f32("trans", {L, 3}, std::vector<float>(m.trans.begin(), m.trans.end()));
    w.add_f32("joints", {L, smpl::kJoints, 3}, smpl::positions(m));
    w.write(out);
  }
  std::printf("frames    %ld\njoints    %d (SMPL)\noutput    %s (%s)\n", static_cast<long>(m.frames), smpl::kJoints,
              out.c_str(), format.c_str());
  return 0;
}

}  // namespace imutext::cli
