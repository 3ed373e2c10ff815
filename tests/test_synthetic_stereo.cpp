// The synthetic accuracy figure (paper Section 7.1) at half resolution: the fisheye intersection
// (renderer, 1 grey level of noise) through the default fisheye rig at scale 0.5 (814 x 618,
// f = 250 px), cylindrically rectified to 814 x 200 (150 x 25 degrees), matched by SGM and by
// hierarchical ZSSD in StereoPipeline, scored against the ground truth rendered through the
// matching virtual rig (eval/synthetic_eval.hpp). Two scene seeds x two frame times.
//
// The bounds are the values measured here (f6d-eval-synthetic --scale 0.5 --seeds 3,4
// --times 0.8,1.6) with margins; the full-size figures are in docs/pipeline.md. Measured:
// SGM bad-1 18.8 % (density 90.0 %), mean |e| 0.48 px, relative depth error at 25-35 m in the
// central 60 degrees mean 4.95 % / median 3.2 % (0.5 px model: 9.6 %); ZSSD bad-1 31.1 %
// (density 79.7 %), depth mean 6.5 % / median 3.3 %. Seeds 1,2 and 5,6 gave the same to
// within 0.4 points. The third case matches relative to the road (RoadAligned), the fourth
// adds the fitted road's prior and census rows at the lens's resolution (see there).
#include <cmath>
#include <cstdio>
#include <vector>

#include "f6d/eval/synthetic_eval.hpp"
#include "f6d/pipeline/presets.hpp"
#include "f6d/pipeline/stereo_pipeline.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "test_support.hpp"

namespace {

using Fisheye = f6d::Equidistant<double>;
using Virtual = f6d::Cylindrical<double>;
using SgmPipeline = f6d::StereoPipeline<f6d::presets::CylindricalSgm>;
struct WarpConfig {
  using Camera = Fisheye;
  using Virtual = f6d::Cylindrical<double>;
  using DenseStereo = f6d::presets::RoadCensusSgm8;
};
using WarpPipeline = f6d::StereoPipeline<WarpConfig>;
using PriorPipeline = f6d::StereoPipeline<f6d::presets::CylindricalRoadSgm>;
using ZssdPipeline = f6d::StereoPipeline<f6d::presets::CylindricalZssd>;
using Evaluator = f6d::SyntheticStereoEvaluator<f6d::CylindricalStereo<double>>;

struct Scores {
  std::vector<f6d::BandScores> sgm, zssd, warp, prior;
};

const Scores& scores() {
  static const Scores s = [] {
    f6d::sim::DefaultRigOptions ro;
    ro.scale = 0.5;
    const auto rig = f6d::sim::defaultRig(ro);
    f6d::RectificationOptions rect_opt;
    rect_opt.size = {814, 200};
    const f6d::RectificationMap<Fisheye, Virtual> rect(rig, rect_opt);
    SgmPipeline::Params ps;
    ps.matcher = f6d::presets::rectifiedFisheyeSgm();
    ZssdPipeline::Params pz;
    pz.matcher = f6d::presets::rectifiedFisheyeZssd();
    SgmPipeline sgm(rect, ps);
    ZssdPipeline zssd(rect, pz);
    WarpPipeline::Params pw;
    pw.matcher.sgm = ps.matcher.sgm;
    pw.matcher.cost = ps.matcher.cost;
    WarpPipeline warp(rect, pw);
    PriorPipeline::Params pp;
    pp.matcher = f6d::presets::rectifiedFisheyeRoadSgm();  // prior 4, census lens step 0.65
    pp.matcher.road.fit_tolerance = 4.0;                   // px at half resolution (8 at full size)
    PriorPipeline prior(rect, pp);
    Evaluator es(rect.geometry(), rect.validMask(f6d::StereoSide::kLeft),
                 rect.validMask(f6d::StereoSide::kRight), true);
    Evaluator ez = es, ew = es, ep = es;
    f6d::StereoFrameResult res;
    for (std::uint32_t seed : {3u, 4u}) {
      f6d::sim::IntersectionOptions io;
      io.seed = seed;
      const auto scene = f6d::sim::intersectionScene(io);
      f6d::sim::RenderOptions rop;
      rop.seed = seed;
      rop.gt_left = f6d::sim::kGtNone;
      f6d::sim::StereoRenderer<Fisheye> renderer(rig, f6d::sim::defaultPhotometric(), rop);
      f6d::SyntheticGroundTruth<Virtual> gt(rig, rect.camera(), rect.size());
      f6d::sim::StereoFrame frame;
      const double times[2] = {0.8, 1.6};
      for (int k = 0; k < 2; ++k) {
        renderer.render(scene.scene, times[k], frame, k);
        gt.render(scene.scene, frame.spec);
        sgm.process(frame.left, frame.right, res);
        es.add(res.disparity, res.range, gt);
        zssd.process(frame.left, frame.right, res);
        ez.add(res.disparity, res.range, gt);
        warp.process(frame.left, frame.right, res);
        ew.add(res.disparity, res.range, gt);
        prior.process(frame.left, frame.right, res);
        ep.add(res.disparity, res.range, gt);
      }
    }
    return Scores{es.scores(), ez.scores(), ew.scores(), ep.scores()};
  }();
  return s;
}

void print(const char* name, const std::vector<f6d::BandScores>& s) {
  for (const auto& b : s)
    std::printf(
        "%s |az| %2.0f-%2.0f: %7ld px, bad-1 %.4f, density %.4f, mean |e| %.3f px; depth at "
        "25-35 m: %6ld px, mean %.4f, median %.4f, 0.5 px model %.4f\n",
        name, b.az_lo_deg, b.az_hi_deg, b.disparity.scored, b.disparity.bad1Rate(),
        b.disparity.density(), b.disparity.meanAbs(), b.depth.scored, b.depth.mean(),
        b.depth.median(), b.depth.predicted());
}

}  // namespace

TEST_CASE("synthetic fisheye intersection: SGM accuracy by azimuth (half resolution)") {
  const Scores& s = scores();
  print("sgm ", s.sgm);
  REQUIRE(s.sgm.size() == 4);  // all, 0-30, 30-60, 60-75
  const f6d::BandScores& all = s.sgm[0];
  const f6d::BandScores& centre = s.sgm[1];
  CHECK(all.disparity.scored > 4 * 814 * 200 / 2);
  CHECK(all.disparity.bad1Rate() <= 0.21);
  CHECK(all.disparity.density() >= 0.87);
  CHECK(all.disparity.meanAbs() <= 0.55);
  // Depth at 30 m in the central 60 degrees: within the paper's 0.5 px disparity-noise model.
  CHECK(centre.depth.scored > 20000);
  CHECK(centre.depth.mean() <= 0.058);
  CHECK(centre.depth.median() <= 0.040);
  CHECK(centre.depth.mean() <= centre.depth.predicted());
  // The model's error grows towards the edges of the cylinder (Section 5.1).
  CHECK(s.sgm[1].depth.predicted() < s.sgm[2].depth.predicted());
  CHECK(s.sgm[2].depth.predicted() < s.sgm[3].depth.predicted());
}

TEST_CASE("synthetic fisheye intersection: hierarchical ZSSD accuracy (half resolution)") {
  const Scores& s = scores();
  print("zssd", s.zssd);
  const f6d::BandScores& all = s.zssd[0];
  const f6d::BandScores& centre = s.zssd[1];
  CHECK(all.disparity.bad1Rate() <= 0.35);
  CHECK(all.disparity.density() >= 0.76);
  CHECK(centre.depth.mean() <= 0.075);
  CHECK(centre.depth.median() <= 0.042);
  // The global method is the more accurate one (paper Section 6.1: "SGM yields better results").
  CHECK(s.sgm[0].disparity.bad1Rate() < all.disparity.bad1Rate());
  CHECK(s.sgm[0].disparity.density() > all.disparity.density());
}

TEST_CASE(
    "synthetic fisheye intersection: SGM relative to the road (ground_warp, half resolution)") {
  // Measured: bad-1 12.4 % (density 94.9 %; without the warp 19.7 %), 0-30 degrees 6.4 %
  // (19.7 %); depth at 25-35 m in the central 60 degrees mean 5.1 % / median 3.5 %.
  const Scores& s = scores();
  print("warp", s.warp);
  REQUIRE(s.warp.size() == 4);
  const f6d::BandScores& all = s.warp[0];
  const f6d::BandScores& centre = s.warp[1];
  CHECK(all.disparity.scored == s.sgm[0].disparity.scored);
  CHECK(all.disparity.bad1Rate() <= 0.14);
  CHECK(all.disparity.density() >= 0.93);
  CHECK(centre.disparity.bad1Rate() <= 0.08);
  // The road prior helps most where the road is (the centre), and helps overall.
  CHECK(centre.disparity.bad1Rate() < 0.5 * s.sgm[1].disparity.bad1Rate());
  CHECK(all.disparity.bad1Rate() < s.sgm[0].disparity.bad1Rate() - 0.05);
  // Depth at 30 m in the central 60 degrees stays within the paper's figure.
  CHECK(centre.depth.scored > 20000);
  CHECK(centre.depth.mean() <= 0.06);
  CHECK(centre.depth.median() <= 0.045);
}

TEST_CASE(
    "synthetic fisheye intersection: road plane fitted and favoured, census rows at the lens's "
    "resolution (ground_prior, census_lens_step, half resolution)") {
  // Measured: bad-1 6.9 % (warp alone 12.4 %), density 96.4 %; 0-30 degrees 3.2 %, 30-60
  // 8.0 %, 60-75 12.6 %; depth at 25-35 m in the central 60 degrees mean 4.8 % / median 3.4 %.
  const Scores& s = scores();
  print("prior", s.prior);
  REQUIRE(s.prior.size() == 4);
  const f6d::BandScores& all = s.prior[0];
  const f6d::BandScores& centre = s.prior[1];
  CHECK(all.disparity.scored == s.sgm[0].disparity.scored);
  CHECK(all.disparity.bad1Rate() <= 0.08);
  CHECK(all.disparity.bad1Rate() < s.warp[0].disparity.bad1Rate() - 0.04);
  CHECK(all.disparity.density() >= 0.95);
  CHECK(centre.disparity.bad1Rate() <= 0.045);
  CHECK(s.prior[3].disparity.bad1Rate() < s.warp[3].disparity.bad1Rate() - 0.05);
  CHECK(centre.depth.mean() <= 0.06);
}
