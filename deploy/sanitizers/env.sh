# Runtime options of the sanitizer builds, for every process a test starts. Sourced by
# deploy/test.sh --sanitize; source it by hand to run one sanitized binary.
flowindi_sanitizers_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# A report ends the process with exit code 66, which fails the test that started it.
# new_delete_type_mismatch=0: Fast DDS 2.9.1 (Debian's libfastrtps, not instrumented, not ours to
# rebuild) deletes the StatisticsWriterImpl of every RTPSWriter with a sized delete of another
# type's size, in RTPSWriter::~RTPSWriter, for each DataWriter a node deletes. ASan cannot suppress
# that report by a suppressions file, only switch the check off; the cost is the same check in
# our own code.
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:exitcode=66:strict_string_checks=1:detect_stack_use_after_return=0:check_initialization_order=1:new_delete_type_mismatch=0"
export LSAN_OPTIONS="suppressions=$flowindi_sanitizers_dir/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$flowindi_sanitizers_dir/ubsan.supp"
export TSAN_OPTIONS="exitcode=66:halt_on_error=0:second_deadlock_stack=1:suppressions=$flowindi_sanitizers_dir/tsan.supp"
