rhpos_add_test(ins_sentence_test SOURCES sentence_test.cpp LIBS rhpos_ins)
rhpos_add_test(ins_capture_test SOURCES capture_test.cpp LIBS rhpos_ins)
rhpos_add_test(ins_serial_reader_test SOURCES serial_reader_test.cpp LIBS rhpos_ins util)
rhpos_add_test(ins_sirius_modbus_test SOURCES sirius_modbus_test.cpp LIBS rhpos_ins)
