// gtest expectations over whole ModelContents (round trips, rebuilds).
#pragma once

#include "model/model_content.h"

namespace cpfloc::testing {

// Every array, image and camera record equal; metadata_json is not compared (it names paths).
void ExpectModelArraysEqual(const ModelContent& a, const ModelContent& b);

}  // namespace cpfloc::testing
