#pragma once
/// @file
/// @brief Umbrella header: every production module of fisheye6d that needs nothing beyond
/// Eigen 3.4 and the standard library (CMake target f6d::f6d).
///
/// Not included, because they need further libraries or are not production code:
/// - f6d/io/image_io.hpp: image files (target f6d::io, needs the stb headers);
/// - f6d/io/rig_file.hpp: rig files (target f6d::yaml, needs yaml-cpp);
/// - f6d/sim.hpp: the simulator (rendered scenes with exact ground truth) and the scoring
///   against it (f6d/eval/synthetic_eval.hpp).

#include "f6d/core/atomic_file.hpp"
#include "f6d/core/error.hpp"
#include "f6d/core/memory.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"

#include "f6d/image/convert.hpp"
#include "f6d/image/filter.hpp"
#include "f6d/image/image.hpp"
#include "f6d/image/pyramid.hpp"
#include "f6d/image/sample.hpp"

#include "f6d/camera/concept.hpp"
#include "f6d/camera/cylindrical.hpp"
#include "f6d/camera/double_sphere.hpp"
#include "f6d/camera/equidistant.hpp"
#include "f6d/camera/kannala_brandt4.hpp"
#include "f6d/camera/pinhole.hpp"
#include "f6d/camera/rectified_stereo.hpp"
#include "f6d/camera/stereo_rig.hpp"

#include "f6d/rectify/rectification.hpp"
#include "f6d/rectify/remap.hpp"

#include "f6d/stereo/cost/census.hpp"
#include "f6d/stereo/cost/census_gradient.hpp"
#include "f6d/stereo/cost/concept.hpp"
#include "f6d/stereo/cost/cross_aggregation.hpp"
#include "f6d/stereo/cost/mutual_information.hpp"
#include "f6d/stereo/cost/zssd.hpp"
#include "f6d/stereo/disparity.hpp"
#include "f6d/stereo/hierarchical_zssd.hpp"
#include "f6d/stereo/postprocess.hpp"
#include "f6d/stereo/road_hypothesis.hpp"
#include "f6d/stereo/sgm.hpp"

#include "f6d/pipeline/dense_stereo.hpp"
#include "f6d/pipeline/ground_plane.hpp"
#include "f6d/pipeline/presets.hpp"
#include "f6d/pipeline/stereo_pipeline.hpp"
#include "f6d/pipeline/triangulation.hpp"

#include "f6d/calib/board_views.hpp"
#include "f6d/calib/calibrate.hpp"
#include "f6d/calib/chessboard.hpp"
#include "f6d/calib/corner_refine.hpp"
#include "f6d/calib/model_conversion.hpp"
#include "f6d/filter/filter_bank.hpp"
#include "f6d/filter/measurement.hpp"
#include "f6d/motion/ego_motion.hpp"
#include "f6d/objects/clustering.hpp"
#include "f6d/optim/levenberg_marquardt.hpp"
#include "f6d/track/features.hpp"
#include "f6d/track/klt.hpp"
#include "f6d/vision/six_d_vision.hpp"

#include "f6d/eval/disparity_eval.hpp"

#include "f6d/io/cloud_ply.hpp"
#include "f6d/io/ply.hpp"

#include "f6d/viz/colormap.hpp"
#include "f6d/viz/disparity.hpp"
#include "f6d/viz/draw.hpp"
#include "f6d/viz/motion.hpp"
