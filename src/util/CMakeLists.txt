add_library(cpfloc_util STATIC status.cc progress.cc read_only_file.cc mapped_file.cc crc32c.cc descriptor.cc
            allocator.cc untrusted_text.cc escaping_log_formatter.cc)
target_include_directories(cpfloc_util PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(cpfloc_util PUBLIC spdlog::spdlog Threads::Threads)
