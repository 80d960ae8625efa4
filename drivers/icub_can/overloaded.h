#pragma once

/// @file
/// `std::visit(Overloaded{[](const A&) {…}, [](const B&) {…}}, message)`: one lambda per
/// alternative of the protocol's message variants (codec.h).

namespace cubreach::icub_can {

template <typename... Ts>
struct Overloaded : Ts... {
  using Ts::operator()...;
};
template <typename... Ts>
Overloaded(Ts...) -> Overloaded<Ts...>;

}  // namespace cubreach::icub_can
