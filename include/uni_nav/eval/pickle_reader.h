// A restricted reader of Python pickles (protocols 1 to 5, binary opcodes) for the model-ready folder's
// traj_data.pkl: dicts, lists, tuples, numbers, strings, bytes and numpy arrays / scalars. ROS-free, torch-free.
//
// Nothing the pickle names is executed: the only callables understood are numpy's array and scalar reconstruction
// (numpy.core.multiarray._reconstruct + ndarray.__setstate__, numpy.core.numeric._frombuffer for protocol 5 in-band
// buffers, numpy.core.multiarray.scalar, numpy.dtype; also under numpy._core for numpy 2), _codecs.encode (how
// protocol 2 stores bytes), collections.OrderedDict and the builtin containers. Any other global is an error naming
// it. Arrays are converted to double in C order (float16/32/64, signed and unsigned integers, bool; either byte
// order; Fortran order transposed).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace uni_nav {
namespace eval {

struct PyValue;
using PyValuePtr = std::shared_ptr<PyValue>;

struct PyValue {
  enum class Kind { kNone, kBool, kInt, kFloat, kString, kBytes, kList, kTuple, kDict, kArray, kGlobal, kObject };
  Kind kind = Kind::kNone;
  bool boolean = false;
  int64_t integer = 0;
  double number = 0.0;
  std::string text;                                      ///< kString (UTF-8), kBytes, kGlobal ("module.name")
  std::vector<PyValuePtr> items;                         ///< kList, kTuple
  std::vector<std::pair<PyValuePtr, PyValuePtr>> entries;  ///< kDict, in insertion order
  // kArray
  std::string dtype;               ///< numpy type code with byte order, e.g. "<f8"
  std::vector<int64_t> shape;
  std::vector<double> data;        ///< C order
  // kObject: an intermediate result (a numpy dtype, an array before its state arrives)
  std::string object_type;
  bool is_number() const { return kind == Kind::kInt || kind == Kind::kFloat || kind == Kind::kBool; }
  double asDouble() const;
  /// The value of a dict entry with a string key, or nullptr.
  const PyValue* find(const std::string& key) const;
  std::string describe() const;  ///< short type description for messages
};

/// Parses `bytes` (a whole pickle). On failure returns false and sets *error (with the byte offset).
bool readPickle(const std::string& bytes, PyValuePtr* out, std::string* error);
/// Reads and parses a file; errors name the file.
bool readPickleFile(const std::string& path, PyValuePtr* out, std::string* error);

/// A numeric array from an ndarray, a (nested) list/tuple of numbers, or a number: values in C order and the shape.
/// False (with *error) for ragged or non-numeric content.
bool numericArray(const PyValue& value, std::vector<double>* data, std::vector<int64_t>* shape, std::string* error);

}  // namespace eval
}  // namespace uni_nav
