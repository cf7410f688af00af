# Runtime options of the sanitizer builds, for every process a test starts. Sourced by
# deploy/test.sh --sanitize; source it by hand to run one sanitized binary.
flowindi_sanitizers_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# A report ends the process with exit code 66, which fails the test that started it.
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:exitcode=66:strict_string_checks=1:detect_stack_use_after_return=0:check_initialization_order=1"
export LSAN_OPTIONS="suppressions=$flowindi_sanitizers_dir/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$flowindi_sanitizers_dir/ubsan.supp"
export TSAN_OPTIONS="exitcode=66:halt_on_error=0:second_deadlock_stack=1:suppressions=$flowindi_sanitizers_dir/tsan.supp"
