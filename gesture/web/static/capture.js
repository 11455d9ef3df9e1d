// The live page's microphone tap: an AudioWorklet that hands every block of input samples (mono,
// the first channel, at the AudioContext's rate) to the page unchanged.
"use strict";

class Capture extends AudioWorkletProcessor {
  process(inputs) {
    const channel = inputs[0] && inputs[0][0];
    if (channel) this.port.postMessage(channel.slice());
    return true;
  }
}

registerProcessor("gesture-capture", Capture);
