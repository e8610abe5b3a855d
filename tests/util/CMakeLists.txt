cpfloc_add_test(util_tests SOURCES status_test.cc descriptor_test.cc crc32c_test.cc mapped_file_test.cc
                        read_only_file_test.cc untrusted_text_test.cc
                        allocator_test.cc
                LIBS cpfloc_util cpfloc_colmap)
