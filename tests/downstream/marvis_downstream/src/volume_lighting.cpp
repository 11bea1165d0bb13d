// Reads a volume with marvis_render's reader (ITK: DICOM, NIfTI, NRRD, MetaImage) and fills a
// marvis_msgs/SphericalHarmonics with a light from above: what a lab's own node would do.
// Prints one line; exits 1 with the reader's error.
#include <marvis_msgs/SphericalHarmonics.h>
#include <marvis_render/volume_io.hpp>

#include <exception>
#include <iostream>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: volume_lighting VOLUME\n";
    return 2;
  }
  try {
    const marvis_render::Volume volume = marvis_render::readVolume(argv[1]);
    marvis_msgs::SphericalHarmonics sh;
    sh.red[0] = sh.green[0] = sh.blue[0] = 1.0f;
    sh.dominant_direction.z = 1.0;
    std::cout << "volume " << volume.size.x() << "x" << volume.size.y() << "x" << volume.size.z() << ", sh L00 "
              << sh.red[0] << "\n";
    return volume.empty() ? 1 : 0;
  } catch (const std::exception& e) {
    std::cerr << "volume_lighting: " << e.what() << "\n";
    return 1;
  }
}
