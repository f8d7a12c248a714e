#pragma once
/// A time-ordered history that allocates nothing once it has grown to its working size: a vector
/// with a moving head. Dropping the oldest entries only moves the head; the live entries are moved
/// down when the vector is full, so appends never reallocate while the kept span is bounded.
/// Random-access iterators, so the histories can be binary-searched by time.

#include <cstddef>
#include <vector>

namespace rhpos::fusion {

template <class T>
class HistoryBuffer {
 public:
  using iterator = typename std::vector<T>::iterator;
  using const_iterator = typename std::vector<T>::const_iterator;

  /// Room for `n` live entries without an allocation (twice that is held, for the moving head).
  void reserve(size_t n) { items_.reserve(2 * n); }

  iterator begin() { return items_.begin() + static_cast<std::ptrdiff_t>(head_); }
  iterator end() { return items_.end(); }
  const_iterator begin() const { return items_.begin() + static_cast<std::ptrdiff_t>(head_); }
  const_iterator end() const { return items_.end(); }
  size_t size() const { return items_.size() - head_; }
  bool empty() const { return size() == 0; }
  T& front() { return items_[head_]; }
  const T& front() const { return items_[head_]; }
  T& back() { return items_.back(); }
  const T& back() const { return items_.back(); }
  T& operator[](size_t i) { return items_[head_ + i]; }
  const T& operator[](size_t i) const { return items_[head_ + i]; }

  void push_back(const T& v) {
    make_room();
    items_.push_back(v);
  }
  /// Inserts before `pos`; returns an iterator to the new entry.
  iterator insert(iterator pos, const T& v) {
    size_t index = static_cast<size_t>(pos - items_.begin()) - head_;
    make_room();
    return items_.insert(begin() + static_cast<std::ptrdiff_t>(index), v);
  }
  void pop_back() {
    items_.pop_back();
    if (items_.size() == head_) clear();
  }
  void pop_front() {
    if (++head_ == items_.size()) clear();
  }
  void clear() {
    items_.clear();
    head_ = 0;
  }

 private:
  void make_room() {
    if (items_.size() < items_.capacity() || head_ == 0) return;
    items_.erase(items_.begin(), items_.begin() + static_cast<std::ptrdiff_t>(head_));
    head_ = 0;
  }

  std::vector<T> items_;
  size_t head_ = 0;
};

}  // namespace rhpos::fusion
