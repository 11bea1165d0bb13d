// Fuzz target: a MetaImage file (.mha, data inline) through readVolume (fuzz_volume.hpp).
#include "fuzz_volume.hpp"

MARVIS_FUZZ_TARGET { return marvis_render::fuzz::readVolumeFile(data, size, ".mha"); }
