#include "specpoly/render/chain_spec.hpp"

#include <stdexcept>

#include "specpoly/solver/config.hpp"

namespace specpoly {

ChainSpec parse_chain(const std::string &letters, const std::string &arg) {
    check_chain_letters(letters, kMaxRenderVertices, arg);
    ChainSpec c;
    c.vertices = static_cast<int>(letters.size());
    for (int i = 0; i < c.vertices; ++i) {
        const char t = letters[static_cast<std::size_t>(i)];
        c.types[static_cast<std::size_t>(i)] = t == 'R' ? VertexType::reflect : VertexType::refract;
        c.letters[static_cast<std::size_t>(i)] = t;
    }
    return c;
}

std::vector<ChainSpec> parse_chains(const std::vector<std::string> &chains) {
    if (chains.size() > static_cast<std::size_t>(kMaxRenderChains))
        throw std::invalid_argument("chains: at most 6 (R, T, RR, RT, TR, TT)");
    std::vector<ChainSpec> out;
    out.reserve(chains.size());
    for (std::size_t i = 0; i < chains.size(); ++i) {
        out.push_back(parse_chain(chains[i]));
        for (std::size_t j = 0; j < i; ++j)
            if (chains[j] == chains[i]) throw std::invalid_argument("chains: '" + chains[i] + "' given twice");
    }
    return out;
}

}  // namespace specpoly
