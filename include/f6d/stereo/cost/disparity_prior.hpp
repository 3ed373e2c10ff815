#pragma once
/// @file
/// @brief `DisparityPriorCost<Base>`: a unary prior on the disparity as a wrapper around any
/// matching-cost policy -- where the image does not tell, a favoured disparity wins.
///
/// In pixel (x, y) with a finite c = centre(x, y), the costs of the two integer disparities
/// around c are lowered by a tent one disparity wide,
///   C'(x, y, d) = max(0, C(x, y, d) - w(d)),  w(floor c) = weight - a, w(floor c + 1) = a,
///   a = round(weight (c - floor c)),
/// which keeps the sub-pixel position of c; every other cost is Base's. Non-finite centres
/// leave the pixel unchanged. With the road's disparity as the centre (RoadAligned in
/// pipeline/road_aligned.hpp, which fits the road per frame and sets it before every match),
/// the SGM's smoothness term then carries the road into weakly textured regions.
///
/// Not MutualInformationCost::setDisparityPrior: that one learns the cost itself from a
/// disparity map (a hierarchical cost, cost/concept.hpp); this one lowers costs near one, hence
/// the different name, setFavouredDisparity.
///
/// Policy of the matching-cost concept with Base's cost_type and maxCost(); Base's optional
/// members are forwarded (CostWrapper in cost/policy_base.hpp).
/// Threading: prepare() as Base's; costRow() is const and re-entrant.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <utility>

#include "f6d/core/error.hpp"
#include "f6d/image/image.hpp"
#include "f6d/stereo/cost/concept.hpp"
#include "f6d/stereo/cost/policy_base.hpp"

namespace f6d::stereo {

namespace detail {
/// The prior on one cost row: c[x] the favoured disparity of column x (see the file comment).
template <class T>
void applyDisparityPrior(const float* c, int weight, const CostRowLayout& layout, T* out) {
  for (int x = 0; x < layout.width; ++x) {
    const float cx = c[x];
    if (!std::isfinite(cx)) continue;
    const float fl = std::floor(cx);
    const int k0 = int(fl) - layout.d_base;
    const int a = int(std::lround(float(weight) * (cx - fl)));  // weight of k0 + 1
    const int lam[2] = {weight - a, a};
    for (int i = 0; i < 2; ++i) {
      const int k = k0 + i;
      if (lam[i] == 0 || k < layout.valid_begin[x] || k >= layout.valid_end[x]) continue;
      T& v = out[layout.offset[x] + k - layout.span_begin[x]];
      v = T(std::max(0, int(v) - lam[i]));
    }
  }
}
}  // namespace detail

/// @brief Base's costs lowered near a favoured disparity (see the file comment).
/// @tparam Base a (non-hierarchical) matching-cost policy
template <class Base>
class DisparityPriorCost : public CostWrapper<DisparityPriorCost<Base>, Base> {
  static_assert(!kIsHierarchicalCost<Base>,
                "DisparityPriorCost: a hierarchical base cost (mutual information) learns from "
                "a disparity map itself; wrap a census-type cost");
  using Wrapper = CostWrapper<DisparityPriorCost<Base>, Base>;

 public:
  using typename Wrapper::cost_type;
  static constexpr const char* kName = "disparity-prior";

  explicit DisparityPriorCost(Base base = Base()) : Wrapper(std::move(base)) {}

  /// @brief Favours disparity centre(x, y) with `weight` (see the file comment). The view must
  /// outlive the matching and have the images' size (checked by prepare()); weight 0 or an
  /// empty view switches it off. Throws InvalidArgument for a weight outside [0, maxCost()].
  void setFavouredDisparity(ImageView<const float> centre, int weight) {
    require(weight >= 0 && weight <= this->maxCost(),
            "DisparityPriorCost::setFavouredDisparity: weight must be in [0, ", this->maxCost(),
            "], got ", weight);
    centre_ = centre;
    weight_ = centre.empty() ? 0 : weight;
  }
  ImageView<const float> favouredDisparity() const noexcept { return centre_; }
  int weight() const noexcept { return weight_; }

  /// Base's row, lowered around the favoured disparity.
  void costRow(int y, const CostRowLayout& layout, cost_type* out) const {
    this->base_.costRow(y, layout, out);
    if (weight_ > 0) detail::applyDisparityPrior(centre_.row(y), weight_, layout, out);
  }

 private:
  friend Wrapper;

  void prepareImpl(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                   detail::ThreadTeam* team, int threads) {
    this->prepareBase(left, right, team, threads);
    if (weight_ > 0)
      requireSameSize(left, centre_,
                      "DisparityPriorCost::prepare (left image and favoured disparity)");
  }

  ImageView<const float> centre_;
  int weight_ = 0;
};

}  // namespace f6d::stereo
