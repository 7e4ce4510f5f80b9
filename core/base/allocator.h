#pragma once

// Process-wide allocator settings for the programs that run the estimator (server, tools,
// benchmarks). The library itself never changes them: this is a main() decision.

namespace citypose {

// Keeps allocations up to 32 MiB in malloc's arenas and returns freed memory to the system only
// past 256 MiB, instead of glibc's default of a fresh mmap for most blocks over 128 KiB.
//
// Why: one request allocates and frees dozens of full-resolution maps (3 MB per float plane at
// 1024x768). As fresh mappings each costs a page fault per 4 KiB on first touch, which is
// slow on this project's VM: with these settings Localize()'s median fell from 159-169 to
// 137-151 ms on 30 renders, run four times back to back (README, "Where it stands"). The price is
// that each thread's arena keeps its high-water mark (tens of MB per worker) instead of unmapping
// it.
//
// Returns false where the C library has no such knobs (then nothing changes). Call it once,
// first thing in main(), before any thread starts.
bool KeepLargeBuffersInHeap();

}  // namespace citypose
