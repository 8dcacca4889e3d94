#pragma once
// Image<T>: a dense width×height×channels raster, row-major, channels interleaved. DepthImage holds metres as
// float with 0 meaning "no measurement"; ColorImage holds 8-bit RGB.
#include <cassert>
#include <cstdint>
#include <utility>
#include <vector>

namespace mrf3d {

template <class T>
class Image {
 public:
  Image() = default;
  Image(int width, int height, int channels = 1, T fill = T{})
      : width_(width),
        height_(height),
        channels_(channels),
        data_(static_cast<std::size_t>(width) * height * channels, fill) {}
  Image(const Image&) = default;
  Image& operator=(const Image&) = default;
  // A moved-from image is empty (0×0), never a size without pixels.
  Image(Image&& other) noexcept
      : width_(std::exchange(other.width_, 0)),
        height_(std::exchange(other.height_, 0)),
        channels_(std::exchange(other.channels_, 0)),
        data_(std::move(other.data_)) {}
  Image& operator=(Image&& other) noexcept {
    width_ = std::exchange(other.width_, 0);
    height_ = std::exchange(other.height_, 0);
    channels_ = std::exchange(other.channels_, 0);
    data_ = std::move(other.data_);
    other.data_.clear();
    return *this;
  }

  int width() const noexcept { return width_; }
  int height() const noexcept { return height_; }
  int channels() const noexcept { return channels_; }
  bool empty() const noexcept { return data_.empty(); }
  std::size_t size() const noexcept { return data_.size(); }  // width*height*channels

  T& at(int x, int y, int c = 0) noexcept {
    assert(x >= 0 && x < width_ && y >= 0 && y < height_ && c >= 0 && c < channels_);
    return data_[(static_cast<std::size_t>(y) * width_ + x) * channels_ + c];
  }
  const T& at(int x, int y, int c = 0) const noexcept {
    assert(x >= 0 && x < width_ && y >= 0 && y < height_ && c >= 0 && c < channels_);
    return data_[(static_cast<std::size_t>(y) * width_ + x) * channels_ + c];
  }
  T* data() noexcept { return data_.data(); }
  const T* data() const noexcept { return data_.data(); }
  T* row(int y) noexcept { return data_.data() + static_cast<std::size_t>(y) * width_ * channels_; }
  const T* row(int y) const noexcept { return data_.data() + static_cast<std::size_t>(y) * width_ * channels_; }

 private:
  int width_ = 0;        // pixels per row
  int height_ = 0;       // rows
  int channels_ = 0;     // values per pixel
  std::vector<T> data_;  // width*height*channels values
};

using DepthImage = Image<float>;         // metres, 0 = invalid
using ColorImage = Image<std::uint8_t>;  // 3 channels, RGB

}  // namespace mrf3d
