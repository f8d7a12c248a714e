# The layers the build keeps (tests/layers/layers_test.py): includes within each folder's allowance,
# and the rhpos_* libraries' link graph a DAG with perception below fusion.
add_test(NAME layers_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/layers_test.py --source ${PROJECT_SOURCE_DIR}
                 --cmake ${CMAKE_COMMAND})
set_tests_properties(layers_test PROPERTIES TIMEOUT 120)
rhpos_tier(layers_test)
