#pragma once
/// @file
/// @brief What every matching cost would otherwise repeat, written once (CRTP bases, in the way
/// Sophus and manif share code between their groups):
///
/// - `CostPolicy<Derived>` for a cost that computes its own rows: the concept's two prepare()
///   forms (cost/concept.hpp) as one `prepareImpl(left, right, ThreadTeam* team, int threads)`
///   of Derived (team null: one thread), and costRow() as Derived's `costRowIsa<I>` for its
///   run-time instruction set `isa()`.
/// - `CostWrapper<Derived, Base>` for a cost that changes the rows of another one (the way to
///   add a capability to every cost without touching any: CrossAggregatedCost,
///   DisparityPriorCost): Base's cost_type, maxCost() and, where Base has them, the optional
///   members of the concept (setIsa, setDisparityRange, setRightColumnShift,
///   setLensResolution, setRightShear, workspaceBytes), each forwarded to Base; prepare() calls
///   Derived's prepareImpl, whose `prepareBase()` prepares Base with the team when Base can use it.
///   Derived hides any of them by declaring its own.
///
/// Threading: as Derived's.

#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <utility>
#include <vector>

#include "f6d/core/simd.hpp"
#include "f6d/core/thread_team.hpp"
#include "f6d/image/image.hpp"
#include "f6d/stereo/cost/concept.hpp"
#include "f6d/stereo/disparity.hpp"

namespace f6d::stereo {

/// @brief Shared prepare() / costRow() of a cost that computes its own rows (see the file
/// comment). Derived provides `prepareImpl(left, right, detail::ThreadTeam*, int)` (a friend
/// of this base when private), `Isa isa() const` and `template <Isa I> costRowIsa(...)`.
template <class Derived>
class CostPolicy {
 public:
  /// The concept's prepare (one thread).
  void prepare(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right) {
    self().prepareImpl(left, right, nullptr, 1);
  }
  /// The concept's optional team form (the matchers use it).
  void prepare(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
               detail::ThreadTeam& team, int threads) {
    self().prepareImpl(left, right, &team, threads);
  }
  /// The concept's costRow, with the kernels of isa().
  template <class D = Derived>
  void costRow(int y, const CostRowLayout& layout, typename D::cost_type* out) const {
    detail::dispatchCostRow(self(), self().isa(), y, layout, out);
  }

 protected:
  CostPolicy() = default;

 private:
  Derived& self() noexcept { return static_cast<Derived&>(*this); }
  const Derived& self() const noexcept { return static_cast<const Derived&>(*this); }
};

/// @brief Shared forwarding of a cost that wraps `Base` (see the file comment). Derived
/// provides `prepareImpl(left, right, detail::ThreadTeam*, int)` (a friend of this base when
/// private) and costRow().
template <class Derived, class Base>
class CostWrapper {
  static_assert(checkMatchingCost<Base>());

 public:
  using cost_type = typename Base::cost_type;
  using BaseCost = Base;

  Base& base() noexcept { return base_; }
  const Base& base() const noexcept { return base_; }
  /// Base's: the wrapper's costs keep their meaning for the SGM penalties.
  int maxCost() const { return base_.maxCost(); }

  void prepare(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right) {
    self().prepareImpl(left, right, nullptr, 1);
  }
  void prepare(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
               detail::ThreadTeam& team, int threads) {
    self().prepareImpl(left, right, &team, threads);
  }

  /// Forwarded where Base has it (Base's SIMD kernels).
  template <class B = Base, class = std::enable_if_t<detail::HasSetIsa<B>::value>>
  void setIsa(Isa isa) {
    base_.setIsa(isa);
  }
  /// Forwarded where Base has it.
  template <class B = Base, class = std::enable_if_t<detail::HasSetDisparityRange<B>::value>>
  void setDisparityRange(const DisparityRange& range) {
    base_.setDisparityRange(range);
  }
  /// Forwarded where Base has it (CensusCost::setRightColumnShift).
  template <class B = Base, class = std::enable_if_t<detail::HasRightColumnShift<B>::value>>
  void setRightColumnShift(ImageView<const std::int16_t> g) {
    base_.setRightColumnShift(g);
  }
  /// Forwarded where Base has it (CensusCost::setLensResolution).
  template <class B = Base, class = std::enable_if_t<detail::HasLensResolution<B>::value>>
  void setLensResolution(const std::vector<double>& left, const std::vector<double>& right) {
    base_.setLensResolution(left, right);
  }
  /// Forwarded where Base has it (ShearedCensusCost::setRightShear).
  template <class B = Base, class = std::enable_if_t<detail::HasRightShear<B>::value>>
  void setRightShear(ImageView<const float> gx, ImageView<const float> gy) {
    base_.setRightShear(gx, gy);
  }
  /// Base's working memory where it reports it (0 otherwise).
  std::size_t workspaceBytes() const {
    if constexpr (detail::HasWorkspaceBytes<Base>::value)
      return base_.workspaceBytes();
    else
      return 0;
  }

 protected:
  explicit CostWrapper(Base base) : base_(std::move(base)) {}

  /// Base's prepare, with the team where Base has the team form.
  void prepareBase(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                   detail::ThreadTeam* team, int threads) {
    if constexpr (detail::HasTeamPrepare<Base>::value) {
      if (team) {
        base_.prepare(left, right, *team, threads);
        return;
      }
    }
    (void)team;
    (void)threads;
    base_.prepare(left, right);
  }

  Base base_;

 private:
  Derived& self() noexcept { return static_cast<Derived&>(*this); }
};

}  // namespace f6d::stereo
