// Model file: round trip, and rejection of corrupt, truncated and foreign files.
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>

#include "test_util.hpp"

using namespace hm;

namespace {
Model small_hybrid() {
    const auto mesh = hmtest::box_mesh(4, 1, 1, 1.0, 0.25, 0.25);
    auto scene = hmtest::one_region_scene(1e6, 0.4, 1000, 12);
    scene.materials["bone"] = Material{1e9, 0.3, 2000};
    RegionDesc rig;
    rig.name = "rigid";
    rig.kind = RegionKind::Rigid;
    rig.material = "bone";
    rig.select.type = RegionSelect::Type::Box;
    rig.select.box = {{0.74, -1, -1}, {2, 1, 1}};
    scene.regions.insert(scene.regions.begin(), rig);
    auto m = bake(mesh, nullptr, scene);
    REQUIRE_MESSAGE(m.is_ok(), m.message());
    return std::move(m.value());
}
}  // namespace

TEST_CASE("model file round trip is exact") {
    const Model m = small_hybrid();
    const auto path = (std::filesystem::temp_directory_path() / "hm_roundtrip.hmodel").string();
    REQUIRE(save_model(m, path).is_ok());
    auto r = load_model(path);
    REQUIRE_MESSAGE(r.is_ok(), r.message());
    CHECK(r->regions.size() == m.regions.size());
    for (size_t i = 0; i < m.regions.size(); ++i) {
        CHECK(r->regions[i].phi == m.regions[i].phi);
        CHECK(r->regions[i].psi == m.regions[i].psi);
        CHECK(r->regions[i].eigenvalues == m.regions[i].eigenvalues);
        CHECK(r->regions[i].name == m.regions[i].name);
    }
    CHECK(r->boundary_G_raw == m.boundary_G_raw);
    CHECK(serialize_model(*r) == serialize_model(m));
}

TEST_CASE("corrupt, truncated and foreign model files are rejected with a clear error") {
    const auto bytes = serialize_model(small_hybrid());
    SUBCASE("foreign") {
        const std::string txt = "# a text file, not a model\n";
        auto r = deserialize_model(reinterpret_cast<const uint8_t*>(txt.data()), txt.size(), "x.hmodel");
        REQUIRE(!r.is_ok());
        CHECK(r.message().find("x.hmodel: not a hybridmodal model file") == 0);
    }
    SUBCASE("truncated") {
        for (size_t cut : {size_t(10), size_t(28), bytes.size() / 2, bytes.size() - 1}) {
            auto r = deserialize_model(bytes.data(), cut, "t.hmodel");
            REQUIRE(!r.is_ok());
            CHECK(r.message().find("t.hmodel") == 0);
        }
    }
    SUBCASE("flipped bytes: checksum") {
        auto g = hmtest::rng();
        for (int trial = 0; trial < 50; ++trial) {
            auto b = bytes;
            const size_t at = 28 + g() % (b.size() - 28);
            b[at] ^= static_cast<uint8_t>(1 + g() % 255);
            auto r = deserialize_model(b.data(), b.size(), "c.hmodel");
            REQUIRE(!r.is_ok());
            CHECK(r.message().find("checksum") != std::string::npos);
        }
    }
    SUBCASE("wrong version") {
        auto b = bytes;
        b[8] = 99;
        auto r = deserialize_model(b.data(), b.size(), "v.hmodel");
        REQUIRE(!r.is_ok());
        CHECK(r.message().find("version 99") != std::string::npos);
    }
    SUBCASE("missing file") {
        auto r = load_model("/nonexistent/dir/m.hmodel");
        REQUIRE(!r.is_ok());
        CHECK(r.message().find("/nonexistent/dir/m.hmodel") == 0);
    }
}
