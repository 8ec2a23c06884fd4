// Run ids: made by the service, never taken from a client as a path. An id is 12 lowercase hex
// digits: 8 of the creation time (seconds since 1970, so ids sort by age) and 4 random. Every id
// that arrives in a URL is checked with is_run_id before it is joined to the data directory.
#pragma once

#include <string>
#include <string_view>

namespace hopper::server {

// A new id; the caller makes sure no run of that id exists (new_run_id is random in its last
// four digits, so a clash in the same second is possible and is retried).
std::string new_run_id();

// Exactly 12 characters of [0-9a-f].
bool is_run_id(std::string_view id);

}  // namespace hopper::server
