#pragma once
/// @file
/// @brief The matching-cost concept: what every policy in f6d/stereo/cost/ provides, and the
/// layout of the cost rows it delivers.
///
/// A matching cost is a compile-time policy of the matchers (SemiGlobalMatcher<Cost, ...>).
/// It is prepared once per image pair and then asked, row by row, for the cost of every column
/// x and every disparity d of that column's range. A policy `C` provides (checked, with a
/// message naming the missing piece, by f6d::stereo::checkMatchingCost<C>()):
///
///     using cost_type;                 // std::uint8_t or std::uint16_t
///     static constexpr const char* kName;      // "census", "mi", ...
///     int maxCost() const;             // every cost value is in [0, maxCost()]; maxCost() <=
///                                      // kMaxPolicyCost; valid after prepare() (may depend on
///                                      // the configuration, e.g. census window bits)
///     void prepare(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right);
///         // once per pair, into buffers the policy owns and reuses (no allocation when the
///         // size does not grow); throws InvalidArgument for empty or differently sized images
///     void costRow(int y, const CostRowLayout& layout, cost_type* out) const;
///         // writes the costs of row y (0 <= y < height) into `out` in `layout`: for every
///         // column x and every index k in [span_begin[x], span_end[x]) the cost of disparity
///         // d = d_base + k at out[offset[x] + k - span_begin[x]]. Entries whose k lies outside
///         // [valid_begin[x], valid_end[x]) may hold any value, but must be computed without
///         // reading outside the images. Must not throw, must not allocate, and must be safe to
///         // call concurrently for distinct `out` buffers (the SGM runs two passes at once).
///
/// Optional (detected): a second form of prepare that may split its work over two threads,
///     void prepare(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
///                  detail::ThreadTeam& team, int threads);   // team.run(threads, f): f(0), f(1)
/// which the matchers call instead (it must give the same result for any `threads`).
///
/// Optional (detected): `void setDisparityRange(const DisparityRange& range);`, which the SGM
/// calls with the search range before every prepare() (for a cost that precomputes a volume,
/// e.g. CrossAggregatedCost in cross_aggregation.hpp).
///
/// Optional (detected): `std::size_t workspaceBytes() const;`, the policy's working memory,
/// added to the matcher's own report.
///
/// Optional (detected): `static constexpr bool kHierarchical = true;` with
///     int levels() const;               // image halvings (0: full resolution only)
///     int coarseIterations() const;     // match / re-estimate rounds at the coarsest level
///     void setRandomPrior(ImageView<const std::uint8_t> left,
///                         ImageView<const std::uint8_t> right, const DisparityRange& range);
///     void setDisparityPrior(ImageView<const std::uint8_t> left,
///                            ImageView<const std::uint8_t> right, const DisparityImage& d);
/// marks a cost that learns from a disparity map (hierarchical mutual information): the
/// matcher then runs it coarse to fine (Hirschmueller 2008, Section 3.1.4) before the full
/// resolution. See mutual_information.hpp and SemiGlobalMatcher::runHierarchy.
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

#include "f6d/image/image.hpp"
#include "f6d/stereo/detail/thread_team.hpp"
#include "f6d/stereo/disparity.hpp"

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
struct HasWorkspaceBytes : std::false_type {};
template <class C>
struct HasWorkspaceBytes<C, std::void_t<decltype(std::declval<const C&>().workspaceBytes())>>
    : std::true_type {};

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

/// Validates a pair for prepare(): both non-empty and of the same size (InvalidArgument naming
/// `who` otherwise).
inline void requireStereoPair(ImageView<const std::uint8_t> left,
                              ImageView<const std::uint8_t> right, const char* who) {
  requireNonEmpty(left, who);
  requireNonEmpty(right, who);
  requireSameSize(left, right, who);
}

}  // namespace f6d::stereo
