# `rosrun uni_nav NAME` finds exactly one executable (include()d LAST from CMakeLists.txt, after every
# catkin_install_python() and executable target).
#
# rosrun searches `catkin_find --libexec --share uni_nav` (the devel space's lib/uni_nav, and the source folder) and
# `rospack find uni_nav` (the source folder again) for executable files named NAME, skipping only <package>/build/.
# The build folder is catkin_build/ inside the source folder (so that the devel space is found at all), which holds two
# staging copies of every catkin_install_python() script: catkin_generated/installspace/NAME (the install's
# shebang-rewritten copy) and atomic_configure/NAME (the devel relay before it is copied into place). With the source
# script itself and the devel relay that made four, and rosrun refused to choose.
# So: the source scripts are committed without the executable bit (the devel relay runs them with python3; `python3
# scripts/X` works too), and the staging copies lose theirs here (install(PROGRAMS) gives the installed file 0755
# whatever the staging copy's mode). The devel relay devel/lib/uni_nav/NAME is then the only match (found three times as
# the same path, which rosrun's `uniq` folds); test/check_rosrun.py checks every name with rosrun itself.
# Nothing else executable may be called NAME below the source folder: other build folders (e.g. the chair-side
# build) go outside it, install prefixes outside it or below <package>/build/ (which rosrun skips entirely).
file(GLOB UNI_NAV_DEVEL_PROGRAMS LIST_DIRECTORIES false "${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_BIN_DESTINATION}/*")
foreach(relay ${UNI_NAV_DEVEL_PROGRAMS})
  get_filename_component(name "${relay}" NAME)
  foreach(staging "${CMAKE_BINARY_DIR}/atomic_configure/${name}" "${CMAKE_BINARY_DIR}/catkin_generated/installspace/${name}")
    if(EXISTS "${staging}")
      execute_process(COMMAND chmod a-x "${staging}")
    endif()
  endforeach()
  # The relay is copied from atomic_configure/ with that file's mode: keep it executable whatever happened before.
  execute_process(COMMAND chmod a+x "${relay}")
endforeach()

if(CATKIN_ENABLE_TESTING)
  # rosrun (with --prefix echo, so nothing runs) for every executable of the devel space and every uni_nav node type
  # named in launch/*.launch and test/rostest/*.test: exactly one match, the devel space's.
  add_test(NAME rosrun_unique COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${PROJECT_SOURCE_DIR}/test/check_rosrun.py ${PROJECT_SOURCE_DIR}
           ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_BIN_DESTINATION} $<IF:$<BOOL:${UNI_NAV_CHAIR_SIDE}>,chair,full>)
endif()
