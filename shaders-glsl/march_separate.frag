#version 450
#extension GL_GOOGLE_include_directive : require
#define CHANNELS
#define SEPARATE
#include "march_body.glsl"
