# Corpus processing (issue 16), include()d from CMakeLists.txt inside the catkin project after the tools it runs are
# defined (uni_mcap, uni_synth, mcap_to_bag, uni_anonymize, uni_audit; uni_export, uni_dataset_report); docs/corpus.md:
#   uni_corpus          Python 3 (python3-yaml): a manifest or folder of recordings -> validate, recover, anonymize,
#                       export, report, audit per recording (each optional), the dataset and the corpus report over the
#                       finished part, a status per recording and a summary; resumable; -j locally or a Slurm array
#   corpus_pipeline.py  its logic (manifest, options, keys and fingerprints, steps, summary, Slurm scripts), beside the
#                       tool (the devel-space relay execs scripts/uni_corpus with __file__ = its source path)
get_filename_component(UNI_NAV_CORPUS_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)

catkin_install_python(PROGRAMS ${UNI_NAV_CORPUS_ROOT}/scripts/uni_corpus DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(FILES ${UNI_NAV_CORPUS_ROOT}/scripts/corpus_pipeline.py DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # Three 6 s uni_synth recordings (320x180, 10 fps) through every step with the real tools (ground truth as the
  # trajectory until uni_recover exists): full run, a second run doing nothing, SIGKILL + restart with identical
  # outputs, an unreadable recording, errors. About 1-2 min wall on the shared 2-core machine.
  add_test(NAME uni_corpus COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${UNI_NAV_CORPUS_ROOT}/test/corpus/check_uni_corpus.py ${CATKIN_DEVEL_PREFIX}/lib/uni_nav/uni_corpus
           $<TARGET_FILE:uni_synth> ${CMAKE_BINARY_DIR}/uni_corpus_test)
  set_tests_properties(uni_corpus PROPERTIES TIMEOUT 900)
  # A real single-node Slurm (munge + slurm-wlm from Debian, configured in a temporary folder by the test, daemons
  # stopped on every exit path): the corpus through sbatch --array and the collect job. Fails when Slurm cannot start.
  add_test(NAME uni_corpus_slurm COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${UNI_NAV_CORPUS_ROOT}/test/corpus/check_uni_corpus_slurm.py ${CATKIN_DEVEL_PREFIX}/lib/uni_nav/uni_corpus
           $<TARGET_FILE:uni_synth> ${CMAKE_BINARY_DIR}/uni_corpus_slurm_test)
  set_tests_properties(uni_corpus_slurm PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
endif()
