#pragma once
/// @file
/// @brief Umbrella header of the simulator: a ray-casting renderer of textured scenes through
/// any camera model with exact ground truth, the built-in scenes, the paper's default rig, and
/// the scoring of the stereo pipeline against the rendered ground truth. Eigen 3.4 and the
/// standard library only (target f6d::f6d). Production code includes f6d/f6d.hpp, which has
/// none of this.

#include "f6d/f6d.hpp"

#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scene.hpp"
#include "f6d/sim/scenes.hpp"
#include "f6d/sim/sequence.hpp"
#include "f6d/sim/texture.hpp"

#include "f6d/eval/sixd_eval.hpp"
#include "f6d/eval/synthetic_eval.hpp"
