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
///     template <class Geometry>
///     static void prepare(M& m, const RectifiedPairInfo<Geometry>& pair,
///                         const stereo::DisparityRange& range);
///         // once per rig: what is known of the rectified pair (geometry, vehicle frame,
///         // size, the left valid mask, the lens's resolution per column) and the per-column
///         // search range (paper Section 5.1); may allocate
///     static void compute(M& m, ImageView<const std::uint8_t> left,
///                         ImageView<const std::uint8_t> right,
///                         const stereo::DisparityRange& range, stereo::DisparityImage& out);
///         // per frame: dense left disparity (1/16 px, kInvalidDisparity where none); must
///         // not allocate once the first frame has been seen
///     static std::size_t workspaceBytes(const M& m);  // working memory held now
///
/// Optional:
///
///     static const Image<std::uint8_t>* confidence(const M& m);
///         // the per-pixel confidence of the last compute() (0..255; 0 where no disparity
///         // or a filled one: stereo::isFilled), or nullptr; f6d::denseConfidence(m) asks
///
/// Matchers that ignore the mask (SGM) are masked afterwards by the pipeline: a disparity whose
/// left pixel or whose right footprint is outside the lens stays invalid.
///
/// Adding a matcher = adding one specialisation (in this file or next to the matcher; a matcher
/// that wraps another, such as RoadAligned<M> in road_aligned.hpp, specialises it next to
/// itself and forwards to the inner one's).
/// Threading: the adapters are stateless; the matchers' own guarantees apply (results
/// independent of the thread count, one compute() at a time per matcher object).

#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/camera/rectified_stereo.hpp"
#include "f6d/image/image.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/stereo/disparity.hpp"
#include "f6d/stereo/hierarchical_zssd.hpp"
#include "f6d/stereo/sgm.hpp"

namespace f6d {

/// @brief What a matcher is told about the rectified pair it will match, once per rig (the
/// pipeline builds it with describeRectifiedPair()).
/// @tparam Geometry CylindricalStereo<S> or PinholeStereo<S> (camera/rectified_stereo.hpp)
template <class Geometry>
struct RectifiedPairInfo {
  Geometry geometry;                        ///< measure / triangulate (Eq. 5 or Eq. 4)
  Eigen::Isometry3d T_vehicle_rect;         ///< left rectified frame -> vehicle frame
  Size size;                                ///< of both rectified images
  ImageView<const std::uint8_t> left_mask;  ///< 255 where the left pixel has a lens source
  /// Per side (StereoSide order) and column: the source (lens) pixels one rectified row spans
  /// at the middle row, 0 where that row has no source there (CensusParams::lens_step).
  std::vector<double> lens_per_row[2];
};

/// @brief RectifiedPairInfo of a rectification (RectificationMap: geometry(), T_vehicle_rect(),
/// size(), validMask(side), sourcePoint(side, uv, uv_src)). The mask view refers to `rect`.
template <class Rectification>
RectifiedPairInfo<typename Rectification::Geometry> describeRectifiedPair(
    const Rectification& rect) {
  RectifiedPairInfo<typename Rectification::Geometry> info{
      rect.geometry(), rect.T_vehicle_rect(), rect.size(), rect.validMask(StereoSide::kLeft), {}};
  const int W = info.size.width;
  const double yc = 0.5 * (info.size.height - 1);
  for (StereoSide s : {StereoSide::kLeft, StereoSide::kRight}) {
    std::vector<double>& v = info.lens_per_row[s == StereoSide::kLeft ? 0 : 1];
    v.assign(static_cast<std::size_t>(W), 0.0);
    for (int x = 0; x < W; ++x) {
      Eigen::Vector2d a, b;
      if (rect.sourcePoint(s, Eigen::Vector2d(x, yc - 0.5), a) &&
          rect.sourcePoint(s, Eigen::Vector2d(x, yc + 0.5), b))
        v[std::size_t(x)] = (b - a).norm();
    }
  }
  return info;
}

/// @brief Adapter of a dense matcher to the pipeline (see the file comment). The primary
/// template is deliberately empty: a type without a specialisation is not a dense matcher.
template <class M>
struct DenseStereoTraits {};

/// @brief Semi-Global Matching with any matching-cost policy and path count.
template <class Cost, int Paths>
struct DenseStereoTraits<stereo::SemiGlobalMatcher<Cost, Paths>> {
  using Matcher = stereo::SemiGlobalMatcher<Cost, Paths>;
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
  /// A cost with CensusParams::lens_step gets the lens's resolution (setLensResolution).
  template <class Geometry>
  static void prepare(Matcher& m, const RectifiedPairInfo<Geometry>& pair,
                      const stereo::DisparityRange&) {
    if constexpr (stereo::detail::HasLensResolution<Cost>::value)
      m.cost().setLensResolution(pair.lens_per_row[0], pair.lens_per_row[1]);
    else
      (void)m, (void)pair;
  }
  static void compute(Matcher& m, ImageView<const std::uint8_t> left,
                      ImageView<const std::uint8_t> right, const stereo::DisparityRange& range,
                      stereo::DisparityImage& out) {
    m.compute(left, right, range, out);
  }
  static std::size_t workspaceBytes(const Matcher& m) { return m.workspaceBytes(); }
  static const Image<std::uint8_t>* confidence(const Matcher& m) { return &m.confidence(); }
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
  template <class Geometry>
  static void prepare(Matcher& m, const RectifiedPairInfo<Geometry>& pair,
                      const stereo::DisparityRange& range) {
    m.setRange(range);
    m.setValidMask(pair.left_mask);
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
struct HasDensePrepare<
    T, std::void_t<decltype(DenseStereoTraits<T>::prepare(
           std::declval<T&>(), std::declval<const RectifiedPairInfo<CylindricalStereo<double>>&>(),
           std::declval<const stereo::DisparityRange&>()))>> : std::true_type {};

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

template <class T, class = void>
struct HasDenseConfidence : std::false_type {};
template <class T>
struct HasDenseConfidence<
    T, std::void_t<decltype(DenseStereoTraits<T>::confidence(std::declval<const T&>()))>>
    : std::true_type {};

}  // namespace detail

/// The per-pixel confidence of M's last compute() (DenseStereoTraits<M>::confidence), nullptr
/// when the matcher has none.
template <class M>
const Image<std::uint8_t>* denseConfidence(const M& m) {
  if constexpr (detail::HasDenseConfidence<M>::value)
    return DenseStereoTraits<M>::confidence(m);
  else
    return (void)m, nullptr;
}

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
                  "dense stereo: DenseStereoTraits<M> lacks `template <class G> static void "
                  "prepare(M&, const RectifiedPairInfo<G>&, const stereo::DisparityRange&)`");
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
