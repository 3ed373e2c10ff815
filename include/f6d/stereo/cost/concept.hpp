#pragma once
/// @file
/// @brief The matching-cost concept: what every policy in f6d/stereo/cost/ provides, and the
/// layout of the cost rows it delivers.
///
/// A matching cost is a compile-time policy of the matchers (SemiGlobalMatcher<Cost, ...>).
/// It is prepared once per image pair and then asked, row by row, for the cost of every column
/// x and every disparity d of that column's range.
///
/// Required (each detected by the trait named on the right, f6d::stereo::detail::Has...<C>;
/// checkMatchingCost<C>() fails with a message naming the missing piece):
///
///     using cost_type;                 // std::uint8_t or std::uint16_t          HasCostType
///     static constexpr const char* kName;      // "census", "mi", ...           HasCostName
///     int maxCost() const;             // every cost value is in [0, maxCost()]; HasMaxCost
///                                      // maxCost() <= kMaxPolicyCost; valid after prepare()
///                                      // (may depend on the configuration, e.g. census bits)
///     void prepare(ImageView<const std::uint8_t> left,                          HasPrepare
///                  ImageView<const std::uint8_t> right);
///         // once per pair, into buffers the policy owns and reuses (no allocation when the
///         // size does not grow); throws InvalidArgument for empty or differently sized images
///     void costRow(int y, const CostRowLayout& layout, cost_type* out) const;   HasCostRow
///         // writes the costs of row y (0 <= y < height) into `out` in `layout`: for every
///         // column x and every index k in [span_begin[x], span_end[x]) the cost of disparity
///         // d = d_base + k at out[offset[x] + k - span_begin[x]]. Entries whose k lies outside
///         // [valid_begin[x], valid_end[x]) may hold any value, but must be computed without
///         // reading outside the images. Must not throw, must not allocate, and must be safe to
///         // call concurrently for distinct `out` buffers (the SGM runs two passes at once).
///
/// Optional, used by the matchers when present:
///
///     void prepare(left, right, detail::ThreadTeam& team, int threads);      HasTeamPrepare
///         // prepare() split over up to `threads` threads of the team (team.runEach(n, f) with
///         // n <= threads, or team.run(threads, f) for two items); the same result for any
///         // `threads`. The matchers call it with their thread count instead of prepare().
///     void setDisparityRange(const DisparityRange& range);              HasSetDisparityRange
///         // called by the SGM with the search range before every prepare() (a cost that
///         // precomputes a volume, e.g. CrossAggregatedCost)
///     void setIsa(Isa isa);                                                   HasSetIsa
///         // the cost has SIMD kernels of its own; the matcher sets them to its instruction
///         // set (f6d/core/simd.hpp) when it is built
///     std::size_t workspaceBytes() const;                               HasWorkspaceBytes
///         // the policy's working memory, added to the matcher's own report
///     static constexpr bool kHierarchical = true;                  kIsHierarchicalCost<C>
///         // with int levels() const; int coarseIterations() const;
///         //      void setRandomPrior(left, right, const DisparityRange& range);
///         //      void setDisparityPrior(left, right, const DisparityImage& d);
///         // a cost that learns from a disparity map (hierarchical mutual information): the
///         // matcher runs it coarse to fine (Hirschmueller 2008, Section 3.1.4) before the
///         // full resolution (mutual_information.hpp, SemiGlobalMatcher::runHierarchy).
///
/// Optional, used by the road-aligned matcher (pipeline/road_aligned.hpp) and the pipeline's
/// matcher adapters (pipeline/dense_stereo.hpp):
///
///     void setRightColumnShift(ImageView<const std::int16_t> g);        HasRightColumnShift
///         // right descriptors shifted per pixel, R'(x, y) = R(x - g(x, y), y) (census,
///         // census + gradient): matching relative to a known disparity field
///     void setLensResolution(const std::vector<double>& left,            HasLensResolution
///                            const std::vector<double>& right);
///         // per column, the source (lens) pixels one rectified row spans; a census with
///         // CensusParams::lens_step spaces its window rows by it
///     void setRightShear(ImageView<const float> gx, ImageView<const float> gy);  HasRightShear
///         // right windows sheared by a disparity gradient field (ShearedCensusCost)
///     void setFavouredDisparity(ImageView<const float> centre, int weight);
///                                                                      HasFavouredDisparity
///         // the costs near a given disparity lowered (DisparityPriorCost)
///
/// The two prepare() forms, costRow() over the compiled instruction sets and, for a cost that
/// wraps another, the forwarding of the optional members are written once, in
/// cost/policy_base.hpp (CostPolicy, CostWrapper).
///
/// Cost rows are laid out like one row of the SGM's aggregated volume: every column stores a
/// contiguous run of disparities (its "span", a multiple of kCostChunk entries, aligned to
/// kCostChunk in k), columns one after another. k counts from d_base = the range's smallest
/// disparity.
///
/// Threading: the concept requires costRow() to be const and re-entrant (see above);
/// prepare() is not synchronised with costRow().

#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <utility>
#include <vector>

#include "f6d/core/simd.hpp"
#include "f6d/core/thread_team.hpp"
#include "f6d/image/image.hpp"
#include "f6d/stereo/disparity.hpp"

namespace f6d::stereo::detail {
using f6d::detail::ThreadTeam;
}  // namespace f6d::stereo::detail

namespace f6d::stereo {

/// Granularity (entries) of the per-column disparity spans of cost rows and cost volumes.
inline constexpr int kCostChunk = 64;
/// Largest maxCost() a policy may report (keeps the SGM's 16-bit sums exact).
inline constexpr int kMaxPolicyCost = 4095;

/// @brief Where the costs of one image row are stored (see the file comment).
struct CostRowLayout {
  int width = 0;                              ///< number of columns
  int d_base = 0;                             ///< disparity of index k = 0
  const std::int32_t* span_begin = nullptr;   ///< per column: first stored k (multiple of 64)
  const std::int32_t* span_end = nullptr;     ///< per column: one past the last stored k
  const std::int32_t* valid_begin = nullptr;  ///< per column: first k of the search range
  const std::int32_t* valid_end = nullptr;    ///< per column: one past the last valid k
  const std::int64_t* offset = nullptr;       ///< per column: index of (x, span_begin[x])
  std::int64_t row_size = 0;                  ///< entries of one row (sum of the spans)
};

namespace detail {

template <class C, class = void>
struct HasCostType : std::false_type {};
template <class C>
struct HasCostType<C, std::void_t<typename C::cost_type>>
    : std::bool_constant<std::is_same_v<typename C::cost_type, std::uint8_t> ||
                         std::is_same_v<typename C::cost_type, std::uint16_t>> {};

template <class C, class = void>
struct HasCostName : std::false_type {};
template <class C>
struct HasCostName<C, std::void_t<decltype(C::kName)>> : std::true_type {};

template <class C, class = void>
struct HasMaxCost : std::false_type {};
template <class C>
struct HasMaxCost<C, std::void_t<decltype(std::declval<const C&>().maxCost())>>
    : std::is_convertible<decltype(std::declval<const C&>().maxCost()), int> {};

template <class C, class = void>
struct HasPrepare : std::false_type {};
template <class C>
struct HasPrepare<C, std::void_t<decltype(std::declval<C&>().prepare(
                         std::declval<ImageView<const std::uint8_t>>(),
                         std::declval<ImageView<const std::uint8_t>>()))>> : std::true_type {};

template <class C, class = void>
struct HasCostRow : std::false_type {};
template <class C>
struct HasCostRow<
    C, std::void_t<decltype(std::declval<const C&>().costRow(
           0, std::declval<const CostRowLayout&>(), std::declval<typename C::cost_type*>()))>>
    : std::true_type {};

// Optional members of the concept (see the file comment).
template <class C, class = void>
struct HasTeamPrepare : std::false_type {};
template <class C>
struct HasTeamPrepare<
    C, std::void_t<decltype(std::declval<C&>().prepare(
           std::declval<ImageView<const std::uint8_t>>(),
           std::declval<ImageView<const std::uint8_t>>(), std::declval<ThreadTeam&>(), 2))>>
    : std::true_type {};

template <class C, class = void>
struct HasSetDisparityRange : std::false_type {};
template <class C>
struct HasSetDisparityRange<C, std::void_t<decltype(std::declval<C&>().setDisparityRange(
                                   std::declval<const DisparityRange&>()))>> : std::true_type {};

template <class C, class = void>
struct HasSetIsa : std::false_type {};
template <class C>
struct HasSetIsa<C, std::void_t<decltype(std::declval<C&>().setIsa(Isa::Scalar))>>
    : std::true_type {};

template <class C, class = void>
struct HasWorkspaceBytes : std::false_type {};
template <class C>
struct HasWorkspaceBytes<C, std::void_t<decltype(std::declval<const C&>().workspaceBytes())>>
    : std::true_type {};

template <class C, class = void>
struct HasRightColumnShift : std::false_type {};
template <class C>
struct HasRightColumnShift<C, std::void_t<decltype(std::declval<C&>().setRightColumnShift(
                                  std::declval<ImageView<const std::int16_t>>()))>>
    : std::true_type {};

template <class C, class = void>
struct HasLensResolution : std::false_type {};
template <class C>
struct HasLensResolution<C, std::void_t<decltype(std::declval<C&>().setLensResolution(
                                std::declval<const std::vector<double>&>(),
                                std::declval<const std::vector<double>&>()))>> : std::true_type {};

template <class C, class = void>
struct HasRightShear : std::false_type {};
template <class C>
struct HasRightShear<
    C, std::void_t<decltype(std::declval<C&>().setRightShear(
           std::declval<ImageView<const float>>(), std::declval<ImageView<const float>>()))>>
    : std::true_type {};

template <class C, class = void>
struct HasFavouredDisparity : std::false_type {};
template <class C>
struct HasFavouredDisparity<C, std::void_t<decltype(std::declval<C&>().setFavouredDisparity(
                                   std::declval<ImageView<const float>>(), 0))>> : std::true_type {
};

template <class C, class = void>
struct IsHierarchicalCost : std::false_type {};
template <class C>
struct IsHierarchicalCost<C, std::enable_if_t<C::kHierarchical>> : std::true_type {};

}  // namespace detail

/// True when C is a hierarchical cost (declares kHierarchical = true, see the file comment).
template <class C>
inline constexpr bool kIsHierarchicalCost = detail::IsHierarchicalCost<C>::value;

/// @brief Compile-time check of the matching-cost concept; a failing static_assert names the
/// missing piece. Use as `static_assert(checkMatchingCost<C>());`.
template <class C>
constexpr bool checkMatchingCost() {
  static_assert(detail::HasCostType<C>::value,
                "matching cost: missing `using cost_type = std::uint8_t` (or std::uint16_t)");
  static_assert(detail::HasCostName<C>::value,
                "matching cost: missing `static constexpr const char* kName`");
  static_assert(detail::HasMaxCost<C>::value, "matching cost: missing `int maxCost() const`");
  static_assert(detail::HasPrepare<C>::value,
                "matching cost: missing `void prepare(ImageView<const std::uint8_t> left, "
                "ImageView<const std::uint8_t> right)`");
  if constexpr (detail::HasCostType<C>::value) {
    static_assert(detail::HasCostRow<C>::value,
                  "matching cost: missing `void costRow(int y, const CostRowLayout& layout, "
                  "cost_type* out) const`");
  }
  return true;
}

namespace detail {
/// cost.costRowIsa<I>(y, layout, out) for the run-time `isa` (one of the compiled ones).
template <class C>
inline void dispatchCostRow(const C& cost, Isa isa, int y, const CostRowLayout& layout,
                            typename C::cost_type* out) {
  switch (isa) {
    case Isa::Avx512:
      if constexpr (isaCompiled(Isa::Avx512))
        return cost.template costRowIsa<Isa::Avx512>(y, layout, out);
      break;
    case Isa::Avx2:
      if constexpr (isaCompiled(Isa::Avx2))
        return cost.template costRowIsa<Isa::Avx2>(y, layout, out);
      break;
    case Isa::Sse2:
      if constexpr (isaCompiled(Isa::Sse2))
        return cost.template costRowIsa<Isa::Sse2>(y, layout, out);
      break;
    default:
      break;
  }
  cost.template costRowIsa<Isa::Scalar>(y, layout, out);
}
}  // namespace detail

/// Validates a pair for prepare(): both non-empty and of the same size (InvalidArgument naming
/// `who` otherwise).
inline void requireStereoPair(ImageView<const std::uint8_t> left,
                              ImageView<const std::uint8_t> right, const char* who) {
  requireNonEmpty(left, who);
  requireNonEmpty(right, who);
  requireSameSize(left, right, who);
}

}  // namespace f6d::stereo
