tripose_layer(core DEPS nlohmann_json::nlohmann_json Threads::Threads)
