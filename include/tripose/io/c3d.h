// C3D (www.c3d.org, the public "C3D file format user guide"): 3D points,
// no analog data, written and read.
//
// Written: Intel byte order (parameter section processor type 84), floating
// point data (POINT:SCALE = -1), 512-byte blocks:
//   block 1   header: word 1 = parameter block 2 and key 0x50; points; analog
//             measurements 0; first frame 1; last frame (min(frames, 65535));
//             max interpolation gap 0; scale -1.0; data start block; analog
//             samples per frame 0; frame rate.
//   block 2.. parameters: groups POINT (USED, SCALE, RATE, DATA_START,
//             FRAMES, LABELS, DESCRIPTIONS, UNITS), ANALOG (USED 0, RATE,
//             GEN_SCALE), TRIAL (ACTUAL_START_FIELD, ACTUAL_END_FIELD: two
//             16-bit words each, low first, so more than 65535 frames are
//             said), MANUFACTURER (COMPANY, SOFTWARE).
//   then      per frame, per point, x, y, z and the residual word as 4 floats;
//             a missing point is (0, 0, 0, -1), a present one has residual 0.
//
// Read: the header, the parameter section (every group and parameter
// located by name; unknown ones skipped), then the points, in Intel order,
// floating point or 16-bit integer (scaled by POINT:SCALE) data; analog
// samples are skipped. A point whose residual word is negative is missing
// (NaN). DEC and SGI/MIPS files, a bad key, a truncated file or parameters
// that disagree with the file size are errors naming `what`.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace tripose {

struct C3dPoints {
  double frame_rate = 0;            // frames per second (> 0)
  std::string units = "mm";         // POINT:UNITS
  std::vector<std::string> labels;  // one per point (C3D pads them to 16 characters, trimmed on read)
  std::vector<std::string> descriptions;  // optional, one per point
  int64_t frames = 0;
  std::vector<float> xyz;  // frames x points x 3, NaN = missing
  int64_t points() const { return static_cast<int64_t>(labels.size()); }
};

// The file's bytes. Throws for bad input (rate, sizes, a label over 16 or a
// description over 32 characters, more than 65535 points, non-ASCII text).
std::string WriteC3d(const C3dPoints& c3d);

// Parses the bytes of a C3D file.
C3dPoints ReadC3d(const std::string& bytes, const std::string& what);

}  // namespace tripose
