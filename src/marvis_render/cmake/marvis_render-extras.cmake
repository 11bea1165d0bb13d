# marvis_render's libraries are static: a package that links them also links what they use.
find_package(ITK REQUIRED COMPONENTS ITKIOImageBase ITKIOGDCM ITKIONIFTI ITKIONRRD ITKIOMeta)
find_package(ZLIB REQUIRED)
find_package(OpenMP REQUIRED)
list(APPEND marvis_render_LIBRARIES ${ITK_LIBRARIES} gdcmMSFF gdcmDSED gdcmCommon ZLIB::ZLIB OpenMP::OpenMP_CXX)
