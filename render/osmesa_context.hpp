// This thread's off-screen OpenGL context (OSMesa, llvmpipe): the one place of the program that
// knows OSMesa and how VTK's GL look-ups reach it (shared/notes/RENDERING.md). Everything else
// in render/ is ordinary VTK drawing into a vtkGenericOpenGLRenderWindow.
//
// No X and no DISPLAY: Debian's VTK 9.1 is built for X only, so the context is made here and
// VTK is told it is current. GLEW (inside VTK) asks GLX for function pointers; this file defines
// glXGetProcAddress(ARB) to answer from OSMesa and glxewInit to succeed, so the executable must
// link OSMesa before VTK and export these symbols (-rdynamic, set by CMakeLists.txt).
#pragma once

#include <string>

namespace hopper {

// Makes this thread's context current on a width x height RGBA buffer, creating the context
// the first time this thread asks (a core profile 3.2; destroyed when the thread ends). Throws
// std::runtime_error when OSMesa cannot create or bind it.
void make_offscreen_current(int width, int height);

// GL_RENDERER and GL_VERSION of this thread's context ("llvmpipe ..."), for logs and benches.
std::string offscreen_renderer();

}  // namespace hopper
