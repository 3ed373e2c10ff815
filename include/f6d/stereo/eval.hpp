#pragma once
/// @file
/// @brief Forwarding header: disparity evaluation lives in f6d/eval/disparity_eval.hpp.
#include "f6d/eval/disparity_eval.hpp"
