#version 450
#extension GL_GOOGLE_include_directive : require
#define CHANNELS
#include "single_body.glsl"
