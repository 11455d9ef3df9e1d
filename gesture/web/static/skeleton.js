// A BVH hierarchy (the streaming server's "hierarchy" message, docs/streaming.md) and forward
// kinematics of one frame of its channel values, as gesture.motion.joint_positions computes them
// (convention "fk": position channels replace the OFFSET's components; rotations intrinsic, in
// channel order, degrees). Also a recorded stream as BVH text.
"use strict";

(function () {
  const Gesture = window.Gesture;

  Gesture.parseHierarchy = function (text) {
    // {names, parents, offsets, channels: [[name, ...] per joint], columns: first value column per joint}.
    const tokens = text.split(/\s+/).filter(Boolean);
    const names = [], parents = [], offsets = [], channels = [], columns = [];
    const stack = [];
    let pending = null, width = 0;
    for (let i = 0; i < tokens.length && tokens[i] !== "MOTION"; i++) {
      const token = tokens[i];
      if (token === "ROOT" || token === "JOINT") {
        const parent = [...stack].reverse().find((entry) => entry >= 0);
        names.push(tokens[++i]);
        parents.push(parent === undefined ? -1 : parent);
        offsets.push([0, 0, 0]);
        channels.push([]);
        columns.push(width);
        pending = names.length - 1;
      } else if (token === "End") {
        i += 1; // "Site"
        pending = -1;
      } else if (token === "{") {
        stack.push(pending);
      } else if (token === "}") {
        stack.pop();
      } else if (token === "OFFSET") {
        const offset = [Number(tokens[i + 1]), Number(tokens[i + 2]), Number(tokens[i + 3])];
        if (stack[stack.length - 1] >= 0) offsets[stack[stack.length - 1]] = offset;
        i += 3;
      } else if (token === "CHANNELS") {
        const count = Number(tokens[++i]), joint = stack[stack.length - 1];
        channels[joint] = tokens.slice(i + 1, i + 1 + count);
        width += count;
        i += count;
      }
    }
    return { names, parents, offsets, channels, columns, width };
  };

  function axisMatrix(axis, degrees) {
    const a = (degrees * Math.PI) / 180, c = Math.cos(a), s = Math.sin(a);
    if (axis === "X") return [1, 0, 0, 0, c, -s, 0, s, c];
    if (axis === "Y") return [c, 0, s, 0, 1, 0, -s, 0, c];
    return [c, -s, 0, s, c, 0, 0, 0, 1];
  }

  function product(a, b) {
    // Row-major 3 x 3 matrices.
    const out = new Array(9);
    for (let r = 0; r < 3; r++) for (let c = 0; c < 3; c++) {
      out[3 * r + c] = a[3 * r] * b[c] + a[3 * r + 1] * b[3 + c] + a[3 * r + 2] * b[6 + c];
    }
    return out;
  }

  Gesture.jointPositions = function (skeleton, values) {
    // [x, y, z, ...] world position of every joint for one frame's channel `values`.
    const rotations = [], positions = new Array(skeleton.names.length * 3);
    skeleton.names.forEach((_, j) => {
      const translation = skeleton.offsets[j].slice();
      let rotation = [1, 0, 0, 0, 1, 0, 0, 0, 1];
      skeleton.channels[j].forEach((channel, k) => {
        const value = values[skeleton.columns[j] + k], axis = channel[0];
        if (channel.endsWith("position")) translation["XYZ".indexOf(axis)] = value;
        else rotation = product(rotation, axisMatrix(axis, value));
      });
      const parent = skeleton.parents[j];
      if (parent < 0) {
        rotations.push(rotation);
        for (let a = 0; a < 3; a++) positions[3 * j + a] = translation[a];
        return;
      }
      const R = rotations[parent];
      for (let a = 0; a < 3; a++) {
        positions[3 * j + a] = positions[3 * parent + a] + R[3 * a] * translation[0] + R[3 * a + 1] * translation[1] + R[3 * a + 2] * translation[2];
      }
      rotations.push(product(R, rotation));
    });
    return positions;
  };

  Gesture.bvhText = function (hierarchyText, frames) {
    // A BVH file of the hierarchy (ending in "Frame Time: ...") and `frames` (arrays of values).
    const head = hierarchyText.replace(/Frames:\s*\d+/, `Frames: ${frames.length}`).trimEnd();
    return `${head}\n${frames.map((values) => values.join(" ")).join("\n")}\n`;
  };
})();
