# Parser fuzz targets. With SLAIM_FUZZ (clang; tools/fuzz.sh) each is a libFuzzer binary;
# otherwise each is a corpus runner, and CTest replays tests/fuzz/corpus/<target>/ through it,
# so every seed and every crash a fuzzer once found stays fixed.
set(SLAIM_FUZZ_TARGETS config tum_list trajectory ply camera checkpoint)
foreach(name IN LISTS SLAIM_FUZZ_TARGETS)
  if(SLAIM_FUZZ)
    add_executable(fuzz_${name} ${name}.cpp)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(fuzz_${name} ${name}.cpp corpus_main.cpp)
    add_test(NAME fuzz.${name} COMMAND fuzz_${name} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(fuzz.${name} PROPERTIES LABELS fuzz TIMEOUT 300)
  endif()
  target_link_libraries(fuzz_${name} PRIVATE slaim_io)
  # The parsers' private headers (src/io/*.hpp): they are fuzzed apart from what they fill.
  target_include_directories(fuzz_${name} PRIVATE ${CMAKE_SOURCE_DIR}/src/io)
endforeach()
