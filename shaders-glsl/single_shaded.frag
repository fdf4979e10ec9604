#version 450
#extension GL_GOOGLE_include_directive : require
#define SHADED
#include "single_body.glsl"
