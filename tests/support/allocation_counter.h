#pragma once

/// @file
/// Counts the program's calls of the global operator new, for the tests that show real-time code
/// allocates nothing. Linking the target cubreach_test_allocation_counter replaces the global
/// operator new and delete of the whole executable (they count, then use malloc and free).

namespace cubreach::test_support {

/// Every allocation since the program started, counting on or off.
long Allocations();

/// Counts this thread's allocations from now on, until it is turned off again (other threads,
/// e.g. a supervisor publishing to the real-time thread under test, are not counted).
void CountAllocations(bool on);
/// Allocations counted (on any thread that turned counting on), since the last reset.
long CountedAllocations();
void ResetCountedAllocations();

}  // namespace cubreach::test_support
