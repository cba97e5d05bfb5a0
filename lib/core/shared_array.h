// A read-only array whose elements are either owned or borrowed from storage it keeps alive
// (a memory-mapped container file), so gigabyte sections are used where they lie instead of
// being copied: reading a 640x480 × 65536 raw edit (1 GB) took 1.0 s of copying and checking.
#pragma once

#include <algorithm>
#include <cstddef>
#include <initializer_list>
#include <memory>
#include <span>
#include <utility>
#include <vector>

namespace icheat {

template <class T>
class SharedArray {
 public:
  using value_type = T;
  using const_iterator = const T*;
  using iterator = const T*;

  SharedArray() = default;
  SharedArray(std::vector<T> owned) : owned_(std::move(owned)) {}  // NOLINT: a vector is an owned array
  SharedArray(std::initializer_list<T> values) : owned_(values) {}
  // Borrows `view`; `keep_alive` owns the memory it points into.
  static SharedArray borrow(std::span<const T> view, std::shared_ptr<const void> keep_alive) {
    SharedArray a;
    a.view_ = view;
    a.keep_alive_ = std::move(keep_alive);
    a.borrowed_ = true;
    return a;
  }

  bool borrowed() const { return borrowed_; }
  const T* data() const { return borrowed_ ? view_.data() : owned_.data(); }
  std::size_t size() const { return borrowed_ ? view_.size() : owned_.size(); }
  bool empty() const { return size() == 0; }
  const T& operator[](std::size_t i) const { return data()[i]; }
  const T& back() const { return data()[size() - 1]; }
  const T* begin() const { return data(); }
  const T* end() const { return data() + size(); }
  std::span<const T> span() const { return {data(), size()}; }

  // For building in place: the owned elements (a borrowed array becomes an owned copy first).
  std::vector<T>& owned() {
    if (borrowed_) {
      owned_.assign(view_.begin(), view_.end());
      view_ = {};
      keep_alive_.reset();
      borrowed_ = false;
    }
    return owned_;
  }

  friend bool operator==(const SharedArray& a, const SharedArray& b) {
    return std::equal(a.begin(), a.end(), b.begin(), b.end());
  }

 private:
  std::vector<T> owned_;
  std::span<const T> view_;
  std::shared_ptr<const void> keep_alive_;
  bool borrowed_ = false;
};

}  // namespace icheat
