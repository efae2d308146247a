// A chain as the renderer uses it: its vertex types, parsed and validated once per render from
// the letters of RenderConfig::chains (counted from the receiver: "RT" is receiver -> R -> T ->
// light), so that shading points test types instead of re-reading strings.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace specpoly {

enum class VertexType : std::uint8_t { reflect, refract };

// Most vertices of a rendered chain, and most chains of one render: every chain of one or two
// vertices (R, T, RR, RT, TR, TT) once.
inline constexpr int kMaxRenderVertices = 2;
inline constexpr int kMaxRenderChains = 6;

struct ChainSpec {
    int vertices = 0;
    std::array<VertexType, kMaxRenderVertices> types{};
    std::array<char, kMaxRenderVertices + 1> letters{};  // NUL-terminated, for the solver and the beams

    [[nodiscard]] VertexType type(int i) const { return types[static_cast<std::size_t>(i)]; }
    [[nodiscard]] bool reflect(int i) const { return type(i) == VertexType::reflect; }
    [[nodiscard]] VertexType last() const { return type(vertices - 1); }  // the light's side
    [[nodiscard]] const char *c_str() const { return letters.data(); }
    [[nodiscard]] std::string name() const { return letters.data(); }
};

// Throws std::invalid_argument (std::domain_error for more than kMaxRenderVertices vertices),
// naming `arg`, unless `letters` is a chain of R and T.
[[nodiscard]] ChainSpec parse_chain(const std::string &letters, const std::string &arg = "chains");

// Every chain of a render, in order; throws naming "chains" unless they are distinct and at most
// kMaxRenderChains.
[[nodiscard]] std::vector<ChainSpec> parse_chains(const std::vector<std::string> &chains);

}  // namespace specpoly
