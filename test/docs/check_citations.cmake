# The repository is self-contained: comments and documents cite docs/ inside it, never a file outside it.
# Fails (and lists each line) when
#   - a citation of an outside document remains: the authors'-code notes ("reference §x.y", a bare "§x.y",
#     "reference-implementation.md"), ARCHITECTURE.md / STYLE.md, ../shared/ other than the test-data
#     folder ../shared/data, the paper's .tex, or an absolute path of a development machine;
#   - "docs/method.md §X" or "docs/CONVENTIONS.md §X" names an anchor (<a id="X">) the document lacks;
#   - "eq. (X)" names a label that docs/method.md does not state as eq. (X).
# Usage: cmake -DPIVOT_ROOT=<source dir> -P check_citations.cmake
cmake_minimum_required(VERSION 3.16)
if(NOT PIVOT_ROOT)
  message(FATAL_ERROR "pass -DPIVOT_ROOT=<source dir>")
endif()

function(collect_anchors doc out)
  set(anchors "")
  if(EXISTS "${PIVOT_ROOT}/${doc}")
    file(READ "${PIVOT_ROOT}/${doc}" text)
    string(REGEX MATCHALL "<a id=\"[^\"]+\"" defs "${text}")
    foreach(d IN LISTS defs)
      string(REGEX REPLACE "<a id=\"([^\"]+)\"" "\\1" a "${d}")
      list(APPEND anchors "${a}")
    endforeach()
  endif()
  set(${out} "${anchors}" PARENT_SCOPE)
endfunction()

if(NOT EXISTS "${PIVOT_ROOT}/docs/method.md")
  message(FATAL_ERROR "docs/method.md is missing")
endif()
collect_anchors(docs/method.md method_anchors)
collect_anchors(docs/CONVENTIONS.md conventions_anchors)
file(READ "${PIVOT_ROOT}/docs/method.md" method_text)
string(REGEX MATCHALL "eq\\. \\([A-Za-z_][A-Za-z0-9_]*\\)" eq_defs "${method_text}")
set(labels "")
foreach(e IN LISTS eq_defs)
  string(REGEX REPLACE "eq\\. \\(([A-Za-z0-9_]+)\\)" "\\1" l "${e}")
  list(APPEND labels "${l}")
endforeach()

set(globs)
foreach(dir src include apps test bench examples web models docs scripts cmake .ci)
  foreach(ext cpp hpp h c txt cmake md js mjs html css yaml yml urdf xml json sh py in)
    list(APPEND globs "${PIVOT_ROOT}/${dir}/*.${ext}")
  endforeach()
endforeach()
file(GLOB_RECURSE files ${globs})
file(GLOB top "${PIVOT_ROOT}/*.md" "${PIVOT_ROOT}/CMakeLists.txt" "${PIVOT_ROOT}/Makefile"
     "${PIVOT_ROOT}/scripts/*" "${PIVOT_ROOT}/.ci/*")
list(APPEND files ${top})
list(REMOVE_DUPLICATES files)
list(FILTER files EXCLUDE REGEX "/node_modules/|/build[^/]*/|/check_citations\\.cmake$")

set(outside_patterns
  "[Rr]eference[-_ ][Ii]mplementation"
  "[Rr]eference *§"
  "[Rr]ef\\. *§"
  "§ *[0-9]"
  "[Ss]ections? [0-9]+\\.[0-9]"
  "ARCHITECTURE\\.md"
  "STYLE\\.md"
  "\\.\\./shared/[^d]"
  "\\.\\./shared/data/README"
  "huber-hrcmvs-paper"
  "[ (\"'=]/work/")

set(problems 0)
foreach(f IN LISTS files)
  if(IS_DIRECTORY "${f}")
    continue()
  endif()
  file(READ "${f}" text)
  file(RELATIVE_PATH rel "${PIVOT_ROOT}" "${f}")
  foreach(p IN LISTS outside_patterns)
    string(REGEX MATCHALL "[^\n]*${p}[^\n]*" hits "${text}")
    foreach(h IN LISTS hits)
      string(STRIP "${h}" h)
      message(SEND_ERROR "${rel}: cites a file outside the repository (${p}): ${h}")
      math(EXPR problems "${problems} + 1")
    endforeach()
  endforeach()
  foreach(doc method CONVENTIONS)
    string(REGEX MATCHALL "docs/${doc}\\.md`? *§[A-Za-z0-9][-A-Za-z0-9_]*(( *[,/] *)§[A-Za-z0-9][-A-Za-z0-9_]*)*"
           cites "${text}")
    foreach(c IN LISTS cites)
      string(REGEX MATCHALL "§[A-Za-z0-9][-A-Za-z0-9_]*" names "${c}")
      foreach(n IN LISTS names)
        string(SUBSTRING "${n}" 2 -1 anchor)  # "§" is two bytes in UTF-8
        if(doc STREQUAL "method")
          set(known ${method_anchors})
        else()
          set(known ${conventions_anchors})
        endif()
        if(NOT anchor IN_LIST known)
          message(SEND_ERROR "${rel}: docs/${doc}.md has no anchor §${anchor} (cited as '${c}')")
          math(EXPR problems "${problems} + 1")
        endif()
      endforeach()
    endforeach()
  endforeach()
  if(NOT rel STREQUAL "docs/method.md")
    string(REGEX MATCHALL "eqs?\\. \\(?[A-Za-z_][A-Za-z0-9_]*" eqs "${text}")
    foreach(e IN LISTS eqs)
      string(REGEX REPLACE "eqs?\\. \\(?" "" label "${e}")
      if(NOT label IN_LIST labels)
        message(SEND_ERROR "${rel}: eq. (${label}) is not stated in docs/method.md")
        math(EXPR problems "${problems} + 1")
      endif()
    endforeach()
  endif()
endforeach()

list(LENGTH files n)
if(problems GREATER 0)
  message(FATAL_ERROR "${problems} citation problem(s) in ${n} files (cite docs/ inside the repository; add a missing anchor to docs/method.md)")
endif()
message(STATUS "citations: ${n} files, every citation points inside the repository and exists")
