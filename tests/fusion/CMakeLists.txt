rhpos_add_test(frames_test SOURCES frames_test.cpp LIBS rhpos_fusion)
rhpos_add_test(position_eskf_test SOURCES position_eskf_test.cpp LIBS rhpos_fusion)
rhpos_add_test(localizer_test SOURCES localizer_test.cpp LIBS rhpos_fusion rhpos_perception)
