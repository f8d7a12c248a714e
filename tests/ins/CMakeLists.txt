rhpos_add_test(ins_sentence_test SOURCES sentence_test.cpp LIBS rhpos_ins)
