#pragma once

// Process-wide allocator settings for the programs that run the estimator (server, tools,
// benchmarks). The library itself never changes them: this is a main() decision.

namespace citypose {

// Keeps allocations up to 32 MiB in malloc's arenas and returns freed memory to the system only
// past 256 MiB. glibc's default adapts: its mmap threshold rises to the largest block freed, but
// the heap is trimmed back to the system past twice that, so the planes kept going back and
// coming in again. Setting both turns the adaptation off.
//
// Why: one request allocates and frees dozens of full-resolution maps (3 MB per float plane at
// 1024x768), and on this project's VM each first touch of a fresh 4 KiB page faults. On 30
// renders, run four times back to back, Localize()'s median fell from 159-169 to 137-151 ms and
// the page faults over 40 renders from 125k to 22k. The price is that each thread's arena keeps
// its high-water mark (tens of MB per worker) instead of unmapping it.
//
// Returns false where the C library has no such knobs (then nothing changes). Under a
// sanitizer, whose allocator replaces glibc's, it may return either and change nothing. Call it
// once, first thing in main(), before any thread starts (mallopt is not thread-safe).
bool KeepLargeBuffersInHeap();

}  // namespace citypose
