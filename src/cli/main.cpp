// hybridmodal — command-line tool: bake, info, simulate, ...
// Errors go to stderr with exit status 1 (2 for usage errors, 3 for a budget that was not
// met: commands.hpp); never a signal.
#include <exception>
#include <iostream>

#include "cli/commands.hpp"

int main(int argc, char** argv) {
    CLI::App app{"hybridmodal: spectral simulation of hybrid deformable/rigid bodies"};
    app.require_subcommand(1);
    int rc = 0;
    hm::cli::add_bake(app, rc);
    hm::cli::add_info(app, rc);
    hm::cli::add_simulate(app, rc);
    hm::cli::add_devices(app, rc);
    hm::cli::add_bench(app, rc);
    hm::cli::add_render(app, rc);
    hm::cli::add_view(app, rc);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e) == 0 ? 0 : 2;
    } catch (const std::exception& e) {
        std::cerr << "hybridmodal: error: " << e.what() << "\n";
        return 1;
    }
    return rc;
}
