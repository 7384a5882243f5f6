#pragma once
#include <utility>

#include "slaim/gpu/vulkan_api.hpp"

namespace slaim::gpu {

// A Vulkan object with the parent and the call that destroy it. Classes hold every handle
// in one of these, so a constructor that throws half-way releases what it had made, and
// members are destroyed in the reverse order of their declaration.
template <class Handle, class Parent = VkDevice>
class Owned {
 public:
  using Destroy = void(VKAPI_PTR*)(Parent, Handle, const VkAllocationCallbacks*);

  Owned() = default;
  Owned(Parent parent, Handle handle, Destroy destroy) : parent_(parent), handle_(handle), destroy_(destroy) {}
  ~Owned() { reset(); }
  Owned(Owned&& other) noexcept
      : parent_(other.parent_), handle_(std::exchange(other.handle_, Handle{})), destroy_(other.destroy_) {}
  Owned& operator=(Owned&& other) noexcept {
    if (this != &other) {
      reset();
      parent_ = other.parent_;
      handle_ = std::exchange(other.handle_, Handle{});
      destroy_ = other.destroy_;
    }
    return *this;
  }
  Owned(const Owned&) = delete;
  Owned& operator=(const Owned&) = delete;

  Handle get() const { return handle_; }
  const Handle* address() const { return &handle_; }
  explicit operator bool() const { return handle_ != Handle{}; }

  void reset() {
    if (handle_ != Handle{} && destroy_) destroy_(parent_, handle_, nullptr);
    handle_ = Handle{};
  }

 private:
  Parent parent_{};
  Handle handle_{};
  Destroy destroy_ = nullptr;
};

// An instance or a device. One adopted from an application has no destroy call: slaim uses
// it and never destroys it.
template <class Handle>
class OwnedRoot {
 public:
  using Destroy = void(VKAPI_PTR*)(Handle, const VkAllocationCallbacks*);

  OwnedRoot() = default;
  OwnedRoot(Handle handle, Destroy destroy) : handle_(handle), destroy_(destroy) {}
  static OwnedRoot adopted(Handle handle) { return OwnedRoot(handle, nullptr); }
  ~OwnedRoot() { reset(); }
  OwnedRoot(OwnedRoot&& other) noexcept
      : handle_(std::exchange(other.handle_, Handle{})), destroy_(other.destroy_) {}
  OwnedRoot& operator=(OwnedRoot&& other) noexcept {
    if (this != &other) {
      reset();
      handle_ = std::exchange(other.handle_, Handle{});
      destroy_ = other.destroy_;
    }
    return *this;
  }
  OwnedRoot(const OwnedRoot&) = delete;
  OwnedRoot& operator=(const OwnedRoot&) = delete;

  Handle get() const { return handle_; }
  bool owned() const { return destroy_ != nullptr; }
  explicit operator bool() const { return handle_ != Handle{}; }

  void reset() {
    if (handle_ != Handle{} && destroy_) destroy_(handle_, nullptr);
    handle_ = Handle{};
  }

 private:
  Handle handle_{};
  Destroy destroy_ = nullptr;
};

}  // namespace slaim::gpu
