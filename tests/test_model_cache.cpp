// The tools' model cache ("baked on first use"): hit, miss on any bake input change,
// a corrupt entry rebaked, and the cache switched off.
#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "cli/model_cache.cpp"  // NOLINT(bugprone-suspicious-include): the tools' cache, as they run it
#include "test_util.hpp"

TEST_CASE("model cache: baked on first use, then loaded; any bake input change misses; corrupt entries rebake") {
    namespace fs = std::filesystem;
    const fs::path dir = hmtest::unique_temp_dir("hm_cache_test_");
    fs::remove_all(dir);  // the cache makes it
    REQUIRE(setenv("HM_CACHE_DIR", dir.c_str(), 1) == 0);
    auto scene = hm::load_scene(std::string(HM_SCENE_DIR) + "/bar_cantilever.json");
    REQUIRE(scene.is_ok());
    std::string note;
    auto first = hm::cli::bake_scene_cached(*scene, &note);
    REQUIRE(first.is_ok());
    CHECK(note.find("baked, cached at") == 0);
    auto second = hm::cli::bake_scene_cached(*scene, &note);
    REQUIRE(second.is_ok());
    CHECK(note.find("cache hit") == 0);
    CHECK(second->total_modes == first->total_modes);
    CHECK((second->regions[0].eigenvalues - first->regions[0].eigenvalues).norm() == 0.0);

    auto other = *scene;
    other.regions[0].modes += 1;  // a bake input: another entry
    const auto k0 = hm::cli::bake_cache_key(*scene), k1 = hm::cli::bake_cache_key(other);
    REQUIRE(k0.is_ok());
    REQUIRE(k1.is_ok());
    CHECK(*k0 != *k1);
    auto sim_only = *scene;
    sim_only.simulation.dt *= 2;  // not a bake input: same entry
    CHECK(*hm::cli::bake_cache_key(sim_only) == *k0);
    auto unwelded = *scene;
    unwelded.surface_weld = false;  // a bake input (the render vertices of an STL surface)
    CHECK(*hm::cli::bake_cache_key(unwelded) != *k0);

    // Corrupt the entry: it is rebaked, never trusted.
    int entries = 0;
    for (const auto& e : fs::directory_iterator(dir)) {
        ++entries;
        std::ofstream(e.path(), std::ios::binary | std::ios::trunc) << "not a model";
    }
    CHECK(entries == 1);
    auto third = hm::cli::bake_scene_cached(*scene, &note);
    REQUIRE(third.is_ok());
    CHECK(note.find("baked, cached at") == 0);
    CHECK(third->total_modes == first->total_modes);

    REQUIRE(setenv("HM_CACHE_DIR", "off", 1) == 0);
    REQUIRE(hm::cli::bake_scene_cached(*scene, &note).is_ok());
    CHECK(note.find("no cache") != std::string::npos);
    unsetenv("HM_CACHE_DIR");
    fs::remove_all(dir);

    // A missing mesh is an error of the key (the bake reports it the same way).
    auto bad = *scene;
    bad.mesh = (dir / "missing.node").string();
    CHECK(!hm::cli::bake_cache_key(bad).is_ok());
    CHECK(!hm::cli::bake_scene_cached(bad).is_ok());
}
