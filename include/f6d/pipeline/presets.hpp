#pragma once
/// @file
/// @brief Ready-made StereoPipeline configurations for the paper's rig (an equidistant fisheye
/// pair, cylindrical or planar rectification) and matcher parameters for cylindrically
/// rectified fisheye images.
///
/// Why not the matchers' defaults: a cylindrical image of 1628 x 400 pixels over 150 x 25
/// degrees samples the paper's fisheye (f = 500 px) 1.24 times finer horizontally and 1.8 times
/// finer vertically than the lens resolves, so the rectified images are smooth and their
/// texture is weak (the road at grazing angles above all). Wider windows help there: SGM with a
/// center-symmetric 11 x 11 census (60 bits), P1 = 16, P2 = 190 (the largest P2 that keeps the
/// 8-bit path costs: 60 + 190 <= 254) and a 3 x 3 median; hierarchical ZSSD with a 9 x 9
/// window. Chosen by a small sweep on one rendered frame of the intersection (seed 1, t = 1.2 s)
/// and evaluated on others (f6d-eval-synthetic; docs/pipeline.md has the figures).
///
/// Threading: plain types and functions.

#include "f6d/camera/cylindrical.hpp"
#include "f6d/camera/equidistant.hpp"
#include "f6d/camera/pinhole.hpp"
#include "f6d/pipeline/dense_stereo.hpp"
#include "f6d/pipeline/road_aligned.hpp"
#include "f6d/stereo/cost/census.hpp"
#include "f6d/stereo/cost/census_gradient.hpp"
#include "f6d/stereo/cost/cross_aggregation.hpp"
#include "f6d/stereo/cost/disparity_prior.hpp"
#include "f6d/stereo/cost/sheared_census.hpp"
#include "f6d/stereo/hierarchical_zssd.hpp"
#include "f6d/stereo/sgm.hpp"

namespace f6d::presets {

/// SGM with census and 8 paths, the pipeline's global matcher.
using CensusSgm8 = stereo::SemiGlobalMatcher<stereo::CensusCost, 8>;

/// SGM with census relative to the road (RoadAligned: the right descriptors shifted by the
/// road's disparity, the residual matched).
using RoadCensusSgm8 = RoadAligned<CensusSgm8>;
/// The same with the road plane fitted per frame and its disparity favoured in a second pass.
using RoadPriorCensusSgm8 =
    RoadAligned<stereo::SemiGlobalMatcher<stereo::DisparityPriorCost<stereo::CensusCost>, 8>>;
/// The same with the road tracked from frame to frame: one pass per frame (RoadPriorTracked).
using TrackedRoadPriorCensusSgm8 =
    RoadAligned<stereo::SemiGlobalMatcher<stereo::DisparityPriorCost<stereo::CensusCost>, 8>,
                RoadPriorTracked>;
/// The same with this frame's road from a half-resolution first pass (RoadPriorHalfResolution).
using HalfResRoadPriorCensusSgm8 =
    RoadAligned<stereo::SemiGlobalMatcher<stereo::DisparityPriorCost<stereo::CensusCost>, 8>,
                RoadPriorHalfResolution>;
/// SGM with census windows sheared by the road's disparity gradient (RoadAligned shears
/// instead of warping when its cost is a ShearedCensusCost).
using RoadShearedCensusSgm8 = RoadAligned<stereo::SemiGlobalMatcher<stereo::ShearedCensusCost, 8>>;

/// The `accurate` matcher (docs/stereo.md, f6d-stereo --preset accurate): census 9x7 +
/// gradient averaged over cross supports, 16 paths.
using AccurateCost = stereo::CrossAggregatedCost<stereo::CensusGradientCost>;
using AccurateSgm16 = stereo::SemiGlobalMatcher<AccurateCost, 16>;

/// SGM parameters of the `accurate` preset: P1 10, P2 120 adapted with g 20, uniqueness 10 %,
/// median and left-right check 0.5 px on the filtered maps, speckles 100 px, hole filling with
/// mismatches taken from the neighbours that look like the hole (MismatchFill::
/// kSimilarIntensity, tolerance 8 grey levels; docs/stereo.md).
inline stereo::SgmParams accurateSgmParams() {
  stereo::SgmParams p;
  p.p1 = 10;
  p.p2 = 120;
  p.p2_gradient = 20;
  p.uniqueness = 10;
  p.post.lr_max_diff = 0.5f;
  p.post.speckle_size = 100;
  p.post.median = true;
  p.post.fill_holes = true;
  p.post.fill.mismatch = stereo::MismatchFill::kSimilarIntensity;
  p.post.fill.intensity_tolerance = 8;
  return p;
}

/// The whole `accurate` matcher configuration (cost with accuratePreset() supports).
inline DenseStereoTraits<AccurateSgm16>::Params accurateSgm() {
  DenseStereoTraits<AccurateSgm16>::Params p;
  p.sgm = accurateSgmParams();
  p.cost = AccurateCost(stereo::CrossAggregationParams::accuratePreset());
  return p;
}

/// Equidistant fisheye -> cylinder (Eq. 3) -> SGM (paper Sections 4, 5.2).
struct CylindricalSgm {
  using Camera = Equidistant<double>;
  using Virtual = Cylindrical<double>;
  using DenseStereo = CensusSgm8;
};
/// Equidistant fisheye -> cylinder -> the `accurate` SGM (more accurate than CylindricalSgm and
/// not real time; timings in docs/pipeline.md).
struct CylindricalAccurateSgm {
  using Camera = Equidistant<double>;
  using Virtual = Cylindrical<double>;
  using DenseStereo = AccurateSgm16;
};
/// Equidistant fisheye -> cylinder -> census SGM relative to the road plane fitted to every
/// frame, favoured where the image does not tell (f6d-demo's "road" pipeline; parameters:
/// rectifiedFisheyeRoadSgm()).
struct CylindricalRoadSgm {
  using Camera = Equidistant<double>;
  using Virtual = Cylindrical<double>;
  using DenseStereo = RoadPriorCensusSgm8;
};
/// CylindricalRoadSgm with one pass per frame: the road fitted to the previous frame's result
/// is favoured (f6d-stereo --ground-track; parameters: rectifiedFisheyeRoadSgm()).
struct CylindricalTrackedRoadSgm {
  using Camera = Equidistant<double>;
  using Virtual = Cylindrical<double>;
  using DenseStereo = TrackedRoadPriorCensusSgm8;
};
/// CylindricalRoadSgm with the road of each frame fitted to a half-resolution first pass, then
/// one full pass (f6d-demo's road pipeline in real time; parameters: rectifiedFisheyeRoadSgm()).
struct CylindricalHalfResRoadSgm {
  using Camera = Equidistant<double>;
  using Virtual = Cylindrical<double>;
  using DenseStereo = HalfResRoadPriorCensusSgm8;
};
/// Equidistant fisheye -> cylinder -> hierarchical ZSSD (the paper's local method, 5.1).
struct CylindricalZssd {
  using Camera = Equidistant<double>;
  using Virtual = Cylindrical<double>;
  using DenseStereo = stereo::HierarchicalZssd;
};
/// Equidistant fisheye -> plane (the paper's Fig. 6) -> SGM.
struct PlanarSgm {
  using Camera = Equidistant<double>;
  using Virtual = Pinhole<double>;
  using DenseStereo = CensusSgm8;
};

/// SGM parameters for cylindrically rectified fisheye images (see the file comment).
inline DenseStereoTraits<CensusSgm8>::Params rectifiedFisheyeSgm() {
  DenseStereoTraits<CensusSgm8>::Params p;
  stereo::CensusParams c;
  c.window_width = 11;
  c.window_height = 11;
  c.mode = stereo::CensusMode::CenterSymmetric;
  p.cost = stereo::CensusCost(c);
  p.sgm.p1 = 16;
  p.sgm.p2 = 190;
  p.sgm.post.median = true;
  return p;
}

/// rectifiedFisheyeSgm() relative to the road: census rows at the lens's resolution
/// (CensusParams::lens_step 0.65), road prior weight 4, fit tolerance 8 px (for the full
/// 1628 x 400 cylinder; scale it with the image width). Road: RoadPriorCensusSgm8,
/// TrackedRoadPriorCensusSgm8 or HalfResRoadPriorCensusSgm8.
template <class Road = RoadPriorCensusSgm8>
typename DenseStereoTraits<Road>::Params rectifiedFisheyeRoadSgm() {
  const auto plain = rectifiedFisheyeSgm();
  typename DenseStereoTraits<Road>::Params p;
  p.sgm = plain.sgm;
  stereo::CensusParams c = plain.cost.params();
  c.lens_step = 0.65;
  p.cost = stereo::DisparityPriorCost<stereo::CensusCost>(stereo::CensusCost(c));
  p.road.prior_weight = 4;
  p.road.fit_tolerance = 8.0;
  return p;
}

/// Hierarchical ZSSD parameters for cylindrically rectified fisheye images.
inline stereo::HierarchicalZssdParams rectifiedFisheyeZssd() {
  stereo::HierarchicalZssdParams p;
  p.window = 9;
  return p;
}

}  // namespace f6d::presets
