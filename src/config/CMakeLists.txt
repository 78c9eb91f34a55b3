# Configuration files: the TOML reader shared by every file, the gains file. Layer: config.
target_sources(freewrist_config PRIVATE controller_config_file.cpp toml_schema.cpp)
