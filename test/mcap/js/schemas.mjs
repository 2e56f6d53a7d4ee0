// Schemas used by the fixtures: protobuf (.proto text written here, turned into binary
// google.protobuf.FileDescriptorSets), ROS 1 .msg text (rosbag-style concatenated definitions)
// with an own implementation of the ROS 1 md5sum, and a JSON schema.

import { createHash } from "node:crypto";
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);
const protobuf = require("protobufjs");
const descriptor = require("protobufjs/ext/descriptor");

// ---------------------------------------------------------------------------------------------
// Protobuf. Field numbers as in the Foxglove schemas (see shared/docs/mcap-facts.md). Field
// declaration order follows the Foxglove files (e.g. LocationFix declares timestamp = 6 first),
// so the descriptors list fields out of field-number order (protobufjs still encodes message
// fields in ascending field-number order).
export const PROTO_FILES = {
  "google/protobuf/timestamp.proto": `syntax = "proto3";
package google.protobuf;
message Timestamp {
  int64 seconds = 1;
  int32 nanos = 2;
}
`,
  "foxglove/Vector3.proto": `syntax = "proto3";
package foxglove;
message Vector3 {
  double x = 1;
  double y = 2;
  double z = 3;
}
`,
  "foxglove/Quaternion.proto": `syntax = "proto3";
package foxglove;
message Quaternion {
  double x = 1;
  double y = 2;
  double z = 3;
  double w = 4;
}
`,
  "foxglove/Pose.proto": `syntax = "proto3";
import "foxglove/Quaternion.proto";
import "foxglove/Vector3.proto";
package foxglove;
message Pose {
  foxglove.Vector3 position = 1;
  foxglove.Quaternion orientation = 2;
}
`,
  "foxglove/PoseInFrame.proto": `syntax = "proto3";
import "foxglove/Pose.proto";
import "google/protobuf/timestamp.proto";
package foxglove;
message PoseInFrame {
  google.protobuf.Timestamp timestamp = 1;
  string frame_id = 2;
  foxglove.Pose pose = 3;
}
`,
  "foxglove/CompressedImage.proto": `syntax = "proto3";
import "google/protobuf/timestamp.proto";
package foxglove;
message CompressedImage {
  google.protobuf.Timestamp timestamp = 1;
  string frame_id = 4;
  bytes data = 2;
  string format = 3;
}
`,
  "foxglove/RawImage.proto": `syntax = "proto3";
import "google/protobuf/timestamp.proto";
package foxglove;
message RawImage {
  google.protobuf.Timestamp timestamp = 1;
  string frame_id = 7;
  fixed32 width = 2;
  fixed32 height = 3;
  string encoding = 4;
  fixed32 step = 5;
  bytes data = 6;
}
`,
  "foxglove/LocationFix.proto": `syntax = "proto3";
import "google/protobuf/timestamp.proto";
package foxglove;
message LocationFix {
  enum PositionCovarianceType {
    UNKNOWN = 0;
    APPROXIMATED = 1;
    DIAGONAL_KNOWN = 2;
    KNOWN = 3;
  }
  google.protobuf.Timestamp timestamp = 6;
  string frame_id = 7;
  double latitude = 1;
  double longitude = 2;
  double altitude = 3;
  repeated double position_covariance = 4;
  PositionCovarianceType position_covariance_type = 5;
}
`,
};

/** message full name -> file that defines it */
export const PROTO_MESSAGE_FILE = {
  "foxglove.CompressedImage": "foxglove/CompressedImage.proto",
  "foxglove.RawImage": "foxglove/RawImage.proto",
  "foxglove.PoseInFrame": "foxglove/PoseInFrame.proto",
  "foxglove.LocationFix": "foxglove/LocationFix.proto",
};

const parsedFiles = {};
const sharedRoot = new protobuf.Root();
for (const [name, text] of Object.entries(PROTO_FILES)) {
  const alone = protobuf.parse(text, new protobuf.Root(), { keepCase: true });
  parsedFiles[name] = {
    package: alone.package,
    imports: alone.imports ?? [],
    topLevel: alone.root.lookup(alone.package).nestedArray.map((n) => n.name),
  };
  protobuf.parse(text, sharedRoot, { keepCase: true });
}
sharedRoot.resolveAll();

const T = descriptor.FieldDescriptorProto.Type;
const SCALAR = {
  double: T.TYPE_DOUBLE,
  float: T.TYPE_FLOAT,
  int64: T.TYPE_INT64,
  uint64: T.TYPE_UINT64,
  int32: T.TYPE_INT32,
  fixed64: T.TYPE_FIXED64,
  fixed32: T.TYPE_FIXED32,
  bool: T.TYPE_BOOL,
  string: T.TYPE_STRING,
  bytes: T.TYPE_BYTES,
  uint32: T.TYPE_UINT32,
  sfixed32: T.TYPE_SFIXED32,
  sfixed64: T.TYPE_SFIXED64,
  sint32: T.TYPE_SINT32,
  sint64: T.TYPE_SINT64,
};

function enumToDescriptor(e) {
  return { name: e.name, value: Object.entries(e.values).map(([name, number]) => ({ name, number })) };
}

function typeToDescriptor(t) {
  const d = { name: t.name, field: [], nestedType: [], enumType: [] };
  for (const f of t.fieldsArray) {
    const fd = {
      name: f.name,
      number: f.id,
      label: f.repeated ? 3 /* LABEL_REPEATED */ : 1 /* LABEL_OPTIONAL */,
      jsonName: f.name.replace(/_([a-z])/g, (_, c) => c.toUpperCase()),
    };
    if (f.resolvedType instanceof protobuf.Type) {
      fd.type = T.TYPE_MESSAGE;
      fd.typeName = f.resolvedType.fullName; // ".foxglove.Pose"
    } else if (f.resolvedType instanceof protobuf.Enum) {
      fd.type = T.TYPE_ENUM;
      fd.typeName = f.resolvedType.fullName;
    } else {
      if (!(f.type in SCALAR)) throw new Error(`unknown type ${f.type}`);
      fd.type = SCALAR[f.type];
    }
    d.field.push(fd);
  }
  for (const n of t.nestedArray) {
    if (n instanceof protobuf.Type) d.nestedType.push(typeToDescriptor(n));
    else if (n instanceof protobuf.Enum) d.enumType.push(enumToDescriptor(n));
  }
  return d;
}

function fileDescriptor(name, withDeps) {
  const pf = parsedFiles[name];
  const pkg = sharedRoot.lookup(pf.package);
  return {
    name,
    package: pf.package,
    dependency: withDeps ? [...pf.imports] : [],
    messageType: pf.topLevel.map((n) => typeToDescriptor(pkg.get(n))),
    syntax: "proto3",
  };
}

/** files needed by `file`, dependencies first (post-order), the file itself last */
export function protoFileClosure(file) {
  const out = [];
  const visit = (f) => {
    if (out.includes(f)) return;
    for (const d of parsedFiles[f].imports) visit(d);
    out.push(f);
  };
  visit(file);
  return out;
}

/** direct imports as written in the .proto text */
export function protoImports(file) {
  return [...parsedFiles[file].imports];
}

/**
 * Binary google.protobuf.FileDescriptorSet for `messageName` (e.g. "foxglove.RawImage"): its
 * file and every file it imports, dependencies first. withDeps false: every FileDescriptorProto
 * has an empty `dependency` list (what protobufjs Root.toDescriptor() produces).
 */
export function fileDescriptorSet(messageName, { withDeps }) {
  const files = protoFileClosure(PROTO_MESSAGE_FILE[messageName]);
  const set = descriptor.FileDescriptorSet.fromObject({ file: files.map((f) => fileDescriptor(f, withDeps)) });
  return {
    data: descriptor.FileDescriptorSet.encode(set).finish(),
    files,
    dependencies: Object.fromEntries(files.map((f) => [f, withDeps ? protoImports(f) : []])),
  };
}

/** protobufjs Type for encoding, built from the FileDescriptorSet bytes themselves */
export function protoTypeFromSet(setBytes, messageName) {
  const root = protobuf.Root.fromDescriptor(descriptor.FileDescriptorSet.decode(setBytes), { keepCase: true });
  return root.lookupType(messageName);
}

export function decodeFileDescriptorSet(setBytes) {
  return descriptor.FileDescriptorSet.toObject(descriptor.FileDescriptorSet.decode(setBytes), {
    defaults: false,
    enums: String,
  });
}

// ---------------------------------------------------------------------------------------------
// ROS 1. Definitions as rosbag stores them in a connection's message_definition: the main .msg
// text, then for each dependency a line of 80 '=' and "MSG: pkg/Type" followed by its text.
const ROS1_MSGS = {
  "std_msgs/Header": `# Standard metadata for higher-level stamped data types.
# This is generally used to communicate timestamped data 
# in a particular coordinate frame.
# 
# sequence ID: consecutively increasing ID 
uint32 seq
#Two-integer timestamp that is expressed as:
# * stamp.sec: seconds (stamp_secs) since epoch (in Python the variable is called 'secs')
# * stamp.nsec: nanoseconds since stamp_secs (in Python the variable is called 'nsecs')
# time-handling sugar is provided by the client library
time stamp
#Frame this data is associated with
string frame_id
`,
  "geometry_msgs/Quaternion": `# This represents an orientation in free space in quaternion form.

float64 x
float64 y
float64 z
float64 w
`,
  "geometry_msgs/Vector3": `# This represents a vector in free space. 
# It is only meant to represent a direction. Therefore, it does not
# make sense to apply a translation to it (e.g., when applying a 
# generic rigid transformation to a Vector3, tf2 will only apply the
# rotation). If you want your data to be translatable too, use the
# geometry_msgs/Point message instead.

float64 x
float64 y
float64 z`,
  "sensor_msgs/Imu": `# This is a message to hold data from an IMU (Inertial Measurement Unit)
#
# Accelerations should be in m/s^2 (not in g's), and rotational velocity should be in rad/sec
#
# If the covariance of the measurement is known, it should be filled in (if all you know is the 
# variance of each measurement, e.g. from the datasheet, just put those along the diagonal)
# A covariance matrix of all zeros will be interpreted as "covariance unknown", and to use the
# data a covariance will have to be assumed or gotten from some other source
#
# If you have no estimate for one of the data elements (e.g. your IMU doesn't produce an orientation 
# estimate), please set element 0 of the associated covariance matrix to -1
# If you are interpreting this message, please check for a value of -1 in the first element of each 
# covariance matrix, and disregard the associated estimate.

Header header

geometry_msgs/Quaternion orientation
float64[9] orientation_covariance # Row major about x, y, z axes

geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance # Row major about x, y, z axes

geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance # Row major x, y z 
`,
  "std_msgs/String": `string data
`,
};

const ROS1_DEPS = {
  "sensor_msgs/Imu": ["std_msgs/Header", "geometry_msgs/Quaternion", "geometry_msgs/Vector3"],
  "std_msgs/String": [],
};

export const ROS1_EXPECTED_MD5 = {
  "sensor_msgs/Imu": "6a62c6daae103f4ff57a132d6f95cec2",
  "std_msgs/String": "992ce8a1687cec8c8bd883ec73ca41d1",
};

const SEP = "=".repeat(80);

export function ros1FullText(type) {
  let text = ROS1_MSGS[type];
  for (const dep of ROS1_DEPS[type]) {
    text += `\n${SEP}\nMSG: ${dep}\n${ROS1_MSGS[dep]}`;
  }
  return text;
}

const ROS1_BUILTINS = new Set([
  "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32",
  "int64", "uint64", "float32", "float64", "string", "time", "duration",
]);

/** split a concatenated definition into {typeName: text}; the first section is `mainType` */
export function splitRos1Definition(mainType, fullText) {
  const sections = {};
  const lines = fullText.split("\n");
  let current = mainType;
  let buf = [];
  for (const line of lines) {
    if (/^={80,}\s*$/.test(line)) {
      sections[current] = buf.join("\n");
      buf = [];
      current = undefined;
      continue;
    }
    const m = /^MSG:\s*(\S+)\s*$/.exec(line);
    if (current === undefined && m) {
      current = m[1];
      continue;
    }
    buf.push(line);
  }
  sections[current] = buf.join("\n");
  return sections;
}

/**
 * ROS 1 md5sum (the genmsg algorithm), own implementation: per section, constants first as
 * "type name=value", then fields as "type name" for builtins (array suffix kept) or
 * "md5(subtype) name" for message types (array suffix dropped); lines joined by "\n".
 */
export function ros1Md5(mainType, fullText) {
  const sections = splitRos1Definition(mainType, fullText);
  const memo = {};
  const resolve = (type, pkg) => {
    if (type === "Header") return "std_msgs/Header";
    if (type.includes("/")) return type;
    return `${pkg}/${type}`;
  };
  const md5Of = (typeName) => {
    if (memo[typeName]) return memo[typeName];
    const text = sections[typeName];
    if (text === undefined) throw new Error(`definition of ${typeName} missing`);
    const pkg = typeName.split("/")[0];
    const constants = [];
    const fields = [];
    for (const raw of text.split("\n")) {
      let line = raw.trim();
      if (line === "" || line.startsWith("#")) continue;
      const m = /^(\S+)\s+([A-Za-z0-9_]+)\s*=\s*(.*)$/.exec(line);
      if (m) {
        const [, type, name, value] = m;
        const v = type === "string" ? value : value.replace(/\s*#.*$/, "").trim();
        constants.push(`${type} ${name}=${v}`);
        continue;
      }
      line = line.replace(/\s*#.*$/, "");
      const f = /^(\S+)\s+(\S+)$/.exec(line);
      if (!f) throw new Error(`cannot parse line '${raw}' of ${typeName}`);
      const [, fullType, name] = f;
      const base = fullType.replace(/\[\d*\]$/, "");
      if (ROS1_BUILTINS.has(base)) fields.push(`${fullType} ${name}`);
      else fields.push(`${md5Of(resolve(base, pkg))} ${name}`);
    }
    const md5Text = [...constants, ...fields].join("\n");
    memo[typeName] = createHash("md5").update(md5Text).digest("hex");
    return memo[typeName];
  };
  return md5Of(mainType);
}

// ---------------------------------------------------------------------------------------------
// JSON schema for the JSON IMU channel of the chunked fixtures.
export const IMU_JSON_SCHEMA = {
  $schema: "https://json-schema.org/draft/2020-12/schema",
  title: "uni_nav.ImuSample",
  type: "object",
  properties: {
    stamp: {
      type: "object",
      properties: { sec: { type: "integer", minimum: 0 }, nsec: { type: "integer", minimum: 0, maximum: 999999999 } },
    },
    angular_velocity: {
      type: "object",
      properties: { x: { type: "number" }, y: { type: "number" }, z: { type: "number" } },
    },
    linear_acceleration: {
      type: "object",
      properties: { x: { type: "number" }, y: { type: "number" }, z: { type: "number" } },
    },
  },
};
