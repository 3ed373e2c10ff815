#pragma once
/// @file
/// @brief The dense-stereo stage of the pipeline: one adapter (`DenseStereoTraits<M>`) per
/// matcher family, so that StereoPipeline<Config> drives SemiGlobalMatcher (paper Section 5.2)
/// and HierarchicalZssd (Section 5.1) through one interface, chosen at compile time by
/// `Config::DenseStereo`.
///
/// Concept. `DenseStereoTraits<M>` is specialised for every matcher type M the pipeline can
/// use; a specialisation provides (checked by f6d::checkDenseStereo<M>(), whose static_asserts
/// name the missing piece):
///
///     using Params;                                  // everything needed to build M
///     static constexpr const char* kName;            // "sgm", "hierarchical-zssd"
///     static M make(const Params& p);                // throws InvalidArgument for bad params
///     static void prepare(M& m, const stereo::DisparityRange& range,
///                         ImageView<const std::uint8_t> left_mask);
///         // once per rig: the per-column search range (paper Section 5.1) and the left
///         // image's valid mask (255 = the pixel has a source in the lens); may allocate
///     static void compute(M& m, ImageView<const std::uint8_t> left,
///                         ImageView<const std::uint8_t> right,
///                         const stereo::DisparityRange& range, stereo::DisparityImage& out);
///         // per frame: dense left disparity (1/16 px, kInvalidDisparity where none); must
///         // not allocate once the first frame has been seen
///     static std::size_t workspaceBytes(const M& m);  // working memory held now
///
/// Matchers that ignore the mask (SGM) are masked afterwards by the pipeline: a disparity whose
/// left pixel or whose right footprint is outside the lens stays invalid.
///
/// Adding a matcher = adding one specialisation (in this file or next to the matcher).
/// Threading: the adapters are stateless; the matchers' own guarantees apply (results
/// independent of the thread count, one compute() at a time per matcher object).

#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <utility>

#include "f6d/image/image.hpp"
#include "f6d/stereo/disparity.hpp"
#include "f6d/stereo/hierarchical_zssd.hpp"
#include "f6d/stereo/sgm.hpp"

namespace f6d {

/// @brief Adapter of a dense matcher to the pipeline (see the file comment). The primary
/// template is deliberately empty: a type without a specialisation is not a dense matcher.
template <class M>
struct DenseStereoTraits {};

/// @brief Semi-Global Matching with any matching-cost policy and path count.
template <class Cost, int Paths, stereo::Isa I>
struct DenseStereoTraits<stereo::SemiGlobalMatcher<Cost, Paths, I>> {
  using Matcher = stereo::SemiGlobalMatcher<Cost, Paths, I>;
  /// Penalties, checks, post-processing (SgmParams) and the cost policy object (its
  /// parameters: census window, MI levels, ...).
  struct Params {
    stereo::SgmParams sgm{};
    Cost cost{};
  };
  static constexpr const char* kName = "sgm";
  /// Searches the per-column range it is given (negative disparities included).
  static constexpr bool kSearchesRange = true;

  static Matcher make(const Params& p) { return Matcher(p.sgm, p.cost); }
  static void prepare(Matcher&, const stereo::DisparityRange&, ImageView<const std::uint8_t>) {}
  static void compute(Matcher& m, ImageView<const std::uint8_t> left,
                      ImageView<const std::uint8_t> right, const stereo::DisparityRange& range,
                      stereo::DisparityImage& out) {
    m.compute(left, right, range, out);
  }
  static std::size_t workspaceBytes(const Matcher& m) { return m.workspaceBytes(); }
};

/// @brief Hierarchical zero-mean SSD correlation (the paper's local method).
template <>
struct DenseStereoTraits<stereo::HierarchicalZssd> {
  using Matcher = stereo::HierarchicalZssd;
  using Params = stereo::HierarchicalZssdParams;
  static constexpr const char* kName = "hierarchical-zssd";
  static constexpr bool kSearchesRange = false;

  static Matcher make(const Params& p) { return Matcher(p); }
  /// The range replaces the parameters' uniform [min_disparity, min + num); the mask makes
  /// pixels outside the lens ZssdStatus::Masked.
  static void prepare(Matcher& m, const stereo::DisparityRange& range,
                      ImageView<const std::uint8_t> left_mask) {
    m.setRange(range);
    m.setValidMask(left_mask);
  }
  static void compute(Matcher& m, ImageView<const std::uint8_t> left,
                      ImageView<const std::uint8_t> right, const stereo::DisparityRange&,
                      stereo::DisparityImage& out) {
    m.compute(left, right, out);
  }
  static std::size_t workspaceBytes(const Matcher& m) { return m.workspaceBytes(); }
};

namespace detail {

template <class T, class = void>
struct HasDenseParams : std::false_type {};
template <class T>
struct HasDenseParams<T, std::void_t<typename DenseStereoTraits<T>::Params>> : std::true_type {};

template <class T, class = void>
struct HasDenseName : std::false_type {};
template <class T>
struct HasDenseName<T, std::void_t<decltype(DenseStereoTraits<T>::kName)>> : std::true_type {};

template <class T, class = void>
struct HasDenseMake : std::false_type {};
template <class T>
struct HasDenseMake<T, std::void_t<decltype(DenseStereoTraits<T>::make(
                           std::declval<const typename DenseStereoTraits<T>::Params&>()))>>
    : std::is_same<decltype(DenseStereoTraits<T>::make(
                       std::declval<const typename DenseStereoTraits<T>::Params&>())),
                   T> {};

template <class T, class = void>
struct HasDensePrepare : std::false_type {};
template <class T>
struct HasDensePrepare<T, std::void_t<decltype(DenseStereoTraits<T>::prepare(
                              std::declval<T&>(), std::declval<const stereo::DisparityRange&>(),
                              std::declval<ImageView<const std::uint8_t>>()))>> : std::true_type {};

template <class T, class = void>
struct HasDenseCompute : std::false_type {};
template <class T>
struct HasDenseCompute<T, std::void_t<decltype(DenseStereoTraits<T>::compute(
                              std::declval<T&>(), std::declval<ImageView<const std::uint8_t>>(),
                              std::declval<ImageView<const std::uint8_t>>(),
                              std::declval<const stereo::DisparityRange&>(),
                              std::declval<stereo::DisparityImage&>()))>> : std::true_type {};

template <class T, class = void>
struct HasDenseWorkspace : std::false_type {};
template <class T>
struct HasDenseWorkspace<
    T, std::void_t<decltype(DenseStereoTraits<T>::workspaceBytes(std::declval<const T&>()))>>
    : std::true_type {};

}  // namespace detail

/// @brief Compile-time check that M is a dense matcher the pipeline can drive; a failing
/// static_assert names the missing piece. Use as `static_assert(checkDenseStereo<M>());`.
template <class M>
constexpr bool checkDenseStereo() {
  static_assert(detail::HasDenseParams<M>::value,
                "dense stereo: no f6d::DenseStereoTraits<M> specialisation with `using Params` "
                "(use f6d::stereo::SemiGlobalMatcher<Cost, Paths> or "
                "f6d::stereo::HierarchicalZssd, or specialise DenseStereoTraits)");
  if constexpr (detail::HasDenseParams<M>::value) {
    static_assert(detail::HasDenseName<M>::value,
                  "dense stereo: DenseStereoTraits<M> lacks `static constexpr const char* kName`");
    static_assert(detail::HasDenseMake<M>::value,
                  "dense stereo: DenseStereoTraits<M> lacks `static M make(const Params&)`");
    static_assert(detail::HasDensePrepare<M>::value,
                  "dense stereo: DenseStereoTraits<M> lacks `static void prepare(M&, const "
                  "stereo::DisparityRange&, ImageView<const std::uint8_t> left_mask)`");
    static_assert(detail::HasDenseCompute<M>::value,
                  "dense stereo: DenseStereoTraits<M> lacks `static void compute(M&, left, "
                  "right, const stereo::DisparityRange&, stereo::DisparityImage&)`");
    static_assert(detail::HasDenseWorkspace<M>::value,
                  "dense stereo: DenseStereoTraits<M> lacks `static std::size_t "
                  "workspaceBytes(const M&)`");
  }
  return true;
}

}  // namespace f6d
