// cmx info SEQ/: what a sequence folder holds. Reads every frame, so it validates the whole
// sequence (a corrupt frame is reported with its file name and a non-zero exit).
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <limits>

#include "app/command.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/sequence.h"

namespace cmx::app {

void AddInfoCommand(CLI::App& app) {
  struct Args {
    std::string folder;
    bool json = false;
    ConfigArgs config;
    SequenceInputOptions input;
  };
  auto args = std::make_shared<Args>();
  auto* sub = app.add_subcommand("info", "summarize and validate an RGBD sequence (TUM layout)");
  sub->add_option("SEQ", args->folder, "sequence folder")->required();
  sub->add_flag("--json", args->json, "print the summary as JSON");
  AddConfigArgs(sub, &args->config);
  sub->callback([args] {
    OptionSet options;
    options.Add("input", &args->input, "intrinsics for sequences without camera.json");
    ResolveOptions(options, args->config);
    RgbdSequenceReader seq(args->folder, args->input.ToOpenOptions());
    const Camera& c = seq.camera();
    size_t valid = 0, total = 0;
    float zmin = std::numeric_limits<float>::max(), zmax = 0;
    Progress progress("info", seq.size());
    for (int i = 0; i < seq.size(); ++i) {
      const RgbdFrame f = seq.ReadFrame(i);
      for (float z : f.depth.data) {
        if (z > 0) {
          ++valid;
          zmin = std::min(zmin, z);
          zmax = std::max(zmax, z);
        }
      }
      total += f.depth.data.size();
      progress.Step(i + 1);
    }
    progress.Finish();
    Json j;
    j["folder"] = seq.folder();
    j["frames"] = seq.size();
    j["width"] = c.width;
    j["height"] = c.height;
    j["intrinsics"] = {{"fx", c.fx}, {"fy", c.fy}, {"cx", c.cx}, {"cy", c.cy}};
    j["intrinsics_source"] = seq.has_camera_json() ? "camera.json" : (args->input.intrinsics.empty() ? "TUM defaults" : "input.intrinsics");
    j["depth_scale"] = c.depth_scale;
    j["duration_s"] = seq.size() > 1 ? seq.timestamp(seq.size() - 1) - seq.timestamp(0) : 0.0;
    j["valid_depth_fraction"] = total ? static_cast<double>(valid) / total : 0.0;
    j["depth_range_m"] = valid ? Json::array({zmin, zmax}) : Json::array();
    // Ground truth is what cmx synth writes beside the sequence (cmx eval scores against it).
    j["ground_truth"] = PathExists(seq.folder() + "/groundtruth/parts.json");
    if (args->json) {
      std::cout << j.dump(2) << "\n";
      return;
    }
    std::printf("sequence        %s\n", seq.folder().c_str());
    std::printf("frames          %d\n", seq.size());
    std::printf("image           %d x %d\n", c.width, c.height);
    std::printf("intrinsics      fx %.3f  fy %.3f  cx %.3f  cy %.3f  (%s)\n", c.fx, c.fy, c.cx, c.cy,
                j["intrinsics_source"].get<std::string>().c_str());
    std::printf("depth scale     %.1f units/m\n", c.depth_scale);
    std::printf("duration        %.3f s\n", j["duration_s"].get<double>());
    std::printf("valid depth     %.1f %%\n", 100.0 * j["valid_depth_fraction"].get<double>());
    if (valid) std::printf("depth range     %.3f .. %.3f m\n", zmin, zmax);
    std::printf("ground truth    %s\n", j["ground_truth"].get<bool>() ? "yes (groundtruth/, cmx eval scores runs of it)" : "no");
  });
}

}  // namespace cmx::app
