// Test data for the privacy check (issue 16, item 6): a copy of a DICOM series with patient
// identifiers set, so that a replay of the whole chain on it can show that none of them reaches
// a log, a topic, a diagnostic or a saved file.
// Usage: make_identified_series <series dir> <out dir> <patient name> <patient id>
#include <gdcmAnonymizer.h>
#include <gdcmReader.h>
#include <gdcmTrace.h>
#include <gdcmWriter.h>

#include <filesystem>
#include <iostream>
#include <string>

int main(int argc, char** argv) {
  if (argc != 5) {
    std::cerr << "usage: make_identified_series <series dir> <out dir> <patient name> <patient id>\n";
    return 2;
  }
  namespace fs = std::filesystem;
  gdcm::Trace::WarningOff();  // the shared series' first slice is padded with zeros: a warning for each
  const fs::path in = argv[1], out = argv[2];
  const std::string name = argv[3], id = argv[4];
  fs::create_directories(out);
  int written = 0;
  for (const auto& entry : fs::directory_iterator(in)) {
    if (!entry.is_regular_file()) continue;
    gdcm::Reader reader;
    reader.SetFileName(entry.path().c_str());
    if (!reader.Read()) continue;  // not DICOM
    gdcm::Anonymizer tags;
    tags.SetFile(reader.GetFile());
    tags.Replace(gdcm::Tag(0x0010, 0x0010), name.c_str());                  // Patient's Name
    tags.Replace(gdcm::Tag(0x0010, 0x0020), id.c_str());                    // Patient ID
    tags.Replace(gdcm::Tag(0x0010, 0x0030), "19450817");                    // Patient's Birth Date
    tags.Replace(gdcm::Tag(0x0008, 0x0080), (name + " CLINIC").c_str());    // Institution Name
    tags.Replace(gdcm::Tag(0x0008, 0x0090), (name + "^REFERRER").c_str());  // Referring Physician
    tags.Replace(gdcm::Tag(0x0008, 0x1030), (id + " STUDY").c_str());       // Study Description
    gdcm::Writer writer;
    writer.SetFile(tags.GetFile());
    writer.SetFileName((out / entry.path().filename()).c_str());
    if (!writer.Write()) {
      std::cerr << "make_identified_series: cannot write " << (out / entry.path().filename()) << "\n";
      return 1;
    }
    ++written;
  }
  if (written == 0) {
    std::cerr << "make_identified_series: no DICOM file in " << in << "\n";
    return 1;
  }
  std::cout << "make_identified_series: " << written << " slices to " << out << "\n";
  return 0;
}
